"""``hubot record FILE.mcap``: every key of the key space into one MCAP file, until Ctrl-C.

Publications (camera frames, truth, hand, human, events, the published motion state) are
written as they arrive; the queryable-only states (sensing, sim) are asked once a second. Beside
them go the live viewer's channels (``hubot/view/``: camera annotations, joint states, the robot in
3D, its paths, the log), translated as they arrive, so one Foxglove layout opens the live server
and the recording alike; the camera itself is recorded once, on the viewer's ``/camera``.
"""
from __future__ import annotations

import json
import logging
import threading
import time
from pathlib import Path
from typing import Callable

import zenoh
from mcap.writer import CompressionType, Writer

from common.config import Config
from common.errors import HubotError, MessageError
from common.keys import KeySpace
from common.zenoh_session import get_one, open_session
from hubot import mcap_io
from hubot.view.topics import CHANNELS
from hubot.view.translate import Translator

log = logging.getLogger(__name__)
POLL_PERIOD_S = 1.0


class Recorder:
    """Subscribes to ``<prefix>/**`` and writes each sample to an MCAP channel per key."""

    def __init__(self, cfg: Config, path: str | Path, session: zenoh.Session | None = None,
                 on_view: Callable[[str, bytes, int], None] | None = None) -> None:
        """``on_view(topic, message, log_time_ns)`` also gets every viewer message (the demo's live server)."""
        self.path = Path(path).expanduser()
        self.keys = KeySpace(cfg.zenoh.prefix)
        self.prefix = cfg.zenoh.prefix
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = self.path.open("wb")
        except OSError as err:
            raise HubotError(f"cannot write the recording {self.path}: {err}") from None
        self._writer = Writer(self._fh, compression=CompressionType.ZSTD)
        self._writer.start(profile=mcap_io.PROFILE, library=mcap_io.LIBRARY)
        self._writer.add_metadata(mcap_io.METADATA_NAME, {"recording_version": str(mcap_io.RECORDING_VERSION),
                                                          "prefix": self.prefix})
        self._lock = threading.Lock()
        self._channels: dict[str, tuple[int, str]] = {}
        self._schemas: dict[str, int] = {}
        self._view_schemas: dict[tuple[str, str], int] = {}
        self._view_channels: dict[tuple[str, str], int] = {}
        self.translator = Translator(self.prefix, cfg.view.path_s)
        self.on_view = on_view
        self.counts: dict[str, int] = {}
        self.rejected = 0
        self.view_rejected = 0
        self._stop = threading.Event()
        self._own_session = session is None
        self.session = open_session(cfg.zenoh) if session is None else session
        self._sub = self.session.declare_subscriber(f"{self.prefix}/**", self._on_sample)
        self._poller = threading.Thread(target=self._poll, name="record-poll", daemon=True)
        self._poller.start()

    def _channel(self, topic: str) -> tuple[int, str]:
        found = self._channels.get(topic)
        if found is None:
            name, schema, kind = mcap_io.schema_for(mcap_io.suffix_of(topic, self.prefix))
            if name not in self._schemas:
                self._schemas[name] = self._writer.register_schema(name, "jsonschema", json.dumps(schema).encode())
            cid = self._writer.register_channel(topic, "json", self._schemas[name], {"hubot_payload": kind})
            found = self._channels[topic] = (cid, kind)
        return found

    def _view_channel(self, topic: str, kind: str, key: str | None = None) -> int:
        """The channel of a viewer topic (``hubot/view/topics.py``); ``key``: the Zenoh key it records."""
        found = self._view_channels.get((topic, kind))
        if found is None:
            spec = CHANNELS[topic]
            sid = self._view_schemas.get((spec.schema_name, spec.schema_encoding))
            if sid is None:
                sid = self._view_schemas[spec.schema_name, spec.schema_encoding] = self._writer.register_schema(
                    spec.schema_name, spec.schema_encoding, spec.schema)
            meta = {"hubot_payload": kind} | ({"hubot_key": key} if key else {})
            found = self._view_channels[topic, kind] = self._writer.register_channel(topic, spec.message_encoding,
                                                                                     sid, meta)
        return found

    def write(self, topic: str, payload: bytes, log_time_ns: int | None = None) -> None:
        """Write one payload of ``topic`` and its viewer messages; a payload that does not encode is counted."""
        t_ns = time.time_ns() if log_time_ns is None else log_time_ns
        with self._lock:
            if self._writer is None:
                return
            try:
                views = self.translator.translate(topic, payload)
            except MessageError as err:
                views = []
                self.view_rejected += 1
                log.debug("no viewer message for %s: %s", topic, err)
            if mcap_io.suffix_of(topic, self.prefix) in mcap_io.CAMERA_SUFFIXES:
                if not views:  # a camera payload that does not decode is not recorded
                    self.rejected += 1
                    return
                image_topic, data = views[0]
                self._writer.add_message(self._view_channel(image_topic, "camera", topic), log_time=t_ns, data=data,
                                         publish_time=t_ns)
                derived = views[1:]
            else:
                cid, kind = self._channel(topic)
                try:
                    used, data = mcap_io.encode(kind, payload)
                except MessageError as err:
                    self.rejected += 1
                    log.debug("not recorded (%s): %s", topic, err)
                    return
                if used != kind:  # e.g. a non-JSON payload on a JSON key: its own channel
                    cid, kind = self._channel_of_kind(topic, used)
                self._writer.add_message(cid, log_time=t_ns, data=data, publish_time=t_ns)
                derived = views
            for view_topic, data in derived:
                self._writer.add_message(self._view_channel(view_topic, "view"), log_time=t_ns, data=data,
                                         publish_time=t_ns)
            self.counts[topic] = self.counts.get(topic, 0) + 1
        if self.on_view is not None:
            for view_topic, data in views:
                self.on_view(view_topic, data, t_ns)

    def _channel_of_kind(self, topic: str, kind: str) -> tuple[int, str]:
        key = f"{topic}#{kind}"
        if key not in self._channels:
            schema = mcap_io.TEXT_SCHEMA if kind == "text" else mcap_io.BYTES_SCHEMA
            name = schema["title"]
            if name not in self._schemas:
                self._schemas[name] = self._writer.register_schema(name, "jsonschema", json.dumps(schema).encode())
            self._channels[key] = (self._writer.register_channel(topic, "json", self._schemas[name],
                                                                 {"hubot_payload": kind}), kind)
        return self._channels[key]

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            self.write(str(sample.key_expr), sample.payload.to_bytes())
        except Exception:  # a bad sample must not end the recording
            log.exception("recording %s failed", sample.key_expr)

    def _poll(self) -> None:
        """The states that are only queryables, once a second."""
        while not self._stop.wait(POLL_PERIOD_S):
            for key in (self.keys.sensing_state, self.keys.sim_state):
                try:
                    payload = get_one(self.session, key, timeout_s=0.5)
                except zenoh.ZError:
                    payload = None
                if payload is not None:
                    self.write(key, payload)

    @property
    def total(self) -> int:
        with self._lock:
            return sum(self.counts.values())

    def close(self) -> None:
        """Stop subscribing and finish the file (idempotent): the MCAP is complete after this."""
        self._stop.set()
        if self._sub is not None:
            self._sub.undeclare()
            self._sub = None
        self._poller.join(timeout=2.0)
        with self._lock:
            if self._writer is not None:
                self._writer.finish()
                self._fh.close()
                self._writer = None
            self.translator.close()
        if self._own_session:
            self.session.close()

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def run(cfg: Config, path: str, stop: threading.Event, say=print, duration_s: float | None = None) -> int:
    """Record until ``stop`` is set (or ``duration_s`` passed); print a line per 5 s and a summary."""
    end = None if duration_s is None else time.monotonic() + duration_s
    with Recorder(cfg, path) as rec:
        say(f"hubot record: recording {cfg.zenoh.prefix}/** to {rec.path}; Ctrl-C stops")
        while not stop.wait(0.2):
            if end is not None and time.monotonic() >= end:
                break
        counts = dict(rec.counts)
    say(f"hubot record: wrote {sum(counts.values())} messages on {len(counts)} keys to {path}")
    return 0
