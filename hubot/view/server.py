"""``hubot view``: a Foxglove WebSocket server on 127.0.0.1 fed from the Zenoh key space of a running stack.

Two parts with one job each. :class:`ViewServer` is the WebSocket side (the Foxglove SDK's server,
one channel per viewer topic); ``publish`` hands a message to the SDK, which queues it per viewer
and drops that viewer's oldest data when it reads too slowly (``view.backlog``): a stalled viewer
costs only its own frames. :class:`ZenohFeed` is the stack side: its Zenoh callbacks only append
to a bounded queue (so the stack's publishers never wait on this process) and one thread
translates (``hubot/view/translate.py``) and publishes, dropping samples older than ``view.max_lag_s``.
"""
from __future__ import annotations

import collections
import logging
import os
import threading
import time
from typing import Callable

import foxglove
import zenoh

from common.config import Config
from common.config.view import ViewConfig
from common.errors import HubotError, MessageError
from common.zenoh_session import open_session
from hubot.view.topics import CHANNELS
from hubot.view.translate import Translator

log = logging.getLogger(__name__)
#: Samples waiting for the translator at most; beyond it the oldest are dropped (a camera frame is ~60 kB).
QUEUE_LENGTH = 256


class ViewServer:
    """The Foxglove WebSocket server with every viewer channel advertised; ``publish`` never blocks."""

    def __init__(self, cfg: ViewConfig, name: str = "hubot") -> None:
        self.context = foxglove.Context()
        self.channels = {topic: foxglove.Channel(topic, schema=foxglove.Schema(name=spec.schema_name,
                                                                              encoding=spec.schema_encoding,
                                                                              data=spec.schema),
                                                 message_encoding=spec.message_encoding, context=self.context)
                         for topic, spec in CHANNELS.items()}
        try:
            self.server = foxglove.start_server(name=name, host=cfg.host, port=cfg.port, context=self.context,
                                                message_backlog_size=cfg.backlog)
        except Exception as err:  # the SDK raises its own error type for a port in use or a bad address
            raise HubotError(f"cannot start the viewer on {cfg.host}:{cfg.port}: {err} - is another hubot view "
                             f"running? Choose another port with --set view.port=N") from None
        self.host = cfg.host
        self.published = 0

    @property
    def port(self) -> int:
        return self.server.port

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def publish(self, topic: str, data: bytes, log_time_ns: int | None = None) -> None:
        """Send one encoded message on a viewer topic to every subscribed viewer."""
        self.channels[topic].log(data, log_time=log_time_ns)
        self.published += 1

    def close(self) -> None:
        """Stop serving (idempotent)."""
        if self.server is not None:
            self.server.stop()
            self.server = None

    def __enter__(self) -> "ViewServer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ZenohFeed:
    """Subscribes to the translator's keys under ``zenoh.prefix`` and feeds ``sink(topic, message, log_time_ns)``."""

    def __init__(self, cfg: Config, sink: Callable[[str, bytes, int], None],
                 session: zenoh.Session | None = None) -> None:
        self.sink = sink
        self.max_lag_s = cfg.view.max_lag_s
        self.translator = Translator(cfg.zenoh.prefix, cfg.view.path_s)
        self._queue: collections.deque[tuple[str, bytes, int, float]] = collections.deque(maxlen=QUEUE_LENGTH)
        self._cond = threading.Condition()
        self._stop = False
        self.dropped = self.late = self.rejected = self.translated = 0
        self._own = session is None
        self.session = open_session(cfg.zenoh) if session is None else session
        self._subs = [self.session.declare_subscriber(key, self._on_sample) for key in self.translator.keys_wanted]
        self._thread = threading.Thread(target=self._run, name="view-feed", daemon=True)
        self._thread.start()

    def _on_sample(self, sample: zenoh.Sample) -> None:
        item = (str(sample.key_expr), sample.payload.to_bytes(), time.time_ns(), time.monotonic())
        with self._cond:
            if len(self._queue) == self._queue.maxlen:
                self.dropped += 1
            self._queue.append(item)
            self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._queue and not self._stop:
                    self._cond.wait()
                if self._stop:
                    return
                key, payload, t_ns, arrived = self._queue.popleft()
            if time.monotonic() - arrived > self.max_lag_s:
                self.late += 1
                continue
            try:
                out = self.translator.translate(key, payload)
            except MessageError as err:
                self.rejected += 1
                log.debug("no viewer message for %s: %s", key, err)
                continue
            except Exception:  # a translation bug must not end the feed
                self.rejected += 1
                log.exception("translating %s failed", key)
                continue
            self.translated += 1
            for topic, data in out:
                self.sink(topic, data, t_ns)

    def close(self) -> None:
        """Stop subscribing and join the thread (idempotent)."""
        for sub in self._subs:
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass
        self._subs = []
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        self._thread.join(timeout=2.0)
        self.translator.close()
        if self._own:
            self.session.close()
            self._own = False

    def __enter__(self) -> "ZenohFeed":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_hint(server: ViewServer) -> str:
    """What to tell a person: the address, and how to open it in Foxglove with the layout."""
    return (f"{server.url} - in Foxglove: Open connection -> Foxglove WebSocket -> {server.url}, "
            f"then import the layout docs/foxglove-layout.json (docs/view.md)")


def run(cfg: Config, stop: threading.Event, say=print) -> int:
    """Serve until ``stop`` is set; a status line every 30 s."""
    if cfg.view.nice:
        os.nice(cfg.view.nice)  # the viewer yields the CPU to the stack (threads started after this inherit it)
    with ViewServer(cfg.view) as server, ZenohFeed(cfg, server.publish) as feed:
        say(f"hubot view: serving {cfg.zenoh.prefix}/** of {cfg.zenoh.entry} on {open_hint(server)}; Ctrl-C stops")
        next_status = time.monotonic() + 30.0
        while not stop.wait(0.5):
            if time.monotonic() >= next_status:
                next_status += 30.0
                say(f"hubot view: {feed.translated} samples shown, {feed.dropped + feed.late} dropped "
                    f"(the viewer fell behind), {feed.rejected} rejected")
    say("hubot view: stopped")
    return 0
