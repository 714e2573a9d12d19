"""The MCAP layout of a recorded session: one channel per Zenoh key, and the codec both ways.

Camera frames become ``foxglove.CompressedImage`` (PNG, lossless) in JSON encoding, so
Foxglove shows them as images; JSON payloads keep their own text under a JSON schema
named after the message class; bare words (mode, e-stop) become ``{"text": ...}``.
Channel metadata ``hubot_payload`` says how to turn a message back into the payload.
"""
from __future__ import annotations

import base64
import dataclasses
import json
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader

from common.errors import HubotError, MessageError
from common.messages import (CameraFrame, Event, HandSample, HumanObservation, MotionState, SensingState, SimState,
                             SimTruth)

MAGIC = b"\x89MCAP0\r\n"
PROFILE = "hubot"
LIBRARY = "hubot-record"
CAMERA_SUFFIXES = ("sim/camera", "sensing/debug")
#: Key suffix -> message class, for the JSON schema of each channel.
JSON_CLASSES = {"motion/state": MotionState, "motion/events": Event, "sensing/human": HumanObservation,
                "sensing/hand": HandSample, "sensing/state": SensingState, "sim/truth": SimTruth,
                "sim/state": SimState}

COMPRESSED_IMAGE_SCHEMA = {
    "title": "foxglove.CompressedImage", "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"},
        "hubot_frame": {"type": "integer", "description": "camera frame number"},
        "hubot_stamp": {"type": "number", "description": "capture time (s) on the source's clock"},
    },
}
TEXT_SCHEMA = {"title": "hubot.Text", "type": "object", "properties": {"text": {"type": "string"}}}
BYTES_SCHEMA = {"title": "hubot.Bytes", "type": "object",
                "properties": {"data": {"type": "string", "contentEncoding": "base64"}}}


class RecordingError(HubotError):
    """A recording cannot be read: not MCAP, truncated, or not from this project."""


def suffix_of(key: str, prefix: str) -> str:
    """``hubot/sim/camera`` -> ``sim/camera`` (keys outside the prefix stay whole)."""
    return key[len(prefix) + 1:] if key.startswith(prefix + "/") else key


def _json_type(tp: object) -> dict:
    text = str(tp)
    for word, js in (("bool", "boolean"), ("int", "integer"), ("float", "number"), ("str", "string"),
                     ("dict", "object"), ("list", "array")):
        if text.startswith(word) or text.startswith(f"'{word}"):
            return {"type": js}
    return {}


def schema_for(suffix: str) -> tuple[str, dict, str]:
    """(schema name, JSON schema, payload kind) for the channel of a key suffix."""
    if suffix in CAMERA_SUFFIXES:
        return "foxglove.CompressedImage", COMPRESSED_IMAGE_SCHEMA, "camera"
    cls = JSON_CLASSES.get(suffix)
    if cls is not None:
        props = {f.name: _json_type(f.type) for f in dataclasses.fields(cls)}
        return f"hubot.{cls.__name__}", {"title": f"hubot.{cls.__name__}", "type": "object", "properties": props}, "json"
    return "hubot.Text", TEXT_SCHEMA, "text"


def encode(kind: str, payload: bytes) -> tuple[str, bytes]:
    """A Zenoh payload as an MCAP message: (the kind actually used, JSON bytes)."""
    if kind == "camera":
        frame = CameraFrame.decode(payload)
        ok, png = cv2.imencode(".png", cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR))
        if not ok:
            raise MessageError("camera frame: PNG encoding failed")
        sec = int(frame.stamp)
        msg = {"timestamp": {"sec": sec, "nsec": int(round((frame.stamp - sec) * 1e9)) % 1_000_000_000},
               "frame_id": "head_camera", "format": "png", "data": base64.b64encode(png.tobytes()).decode("ascii"),
               "hubot_frame": frame.frame, "hubot_stamp": frame.stamp}
        return "camera", json.dumps(msg).encode()
    if kind == "json":
        try:
            json.loads(payload)
            return "json", bytes(payload)
        except ValueError:
            pass
    try:
        return "text", json.dumps({"text": bytes(payload).decode("utf-8")}).encode()
    except UnicodeDecodeError:
        return "bytes", json.dumps({"data": base64.b64encode(bytes(payload)).decode("ascii")}).encode()


def decode_camera(data: bytes) -> CameraFrame:
    """A recorded ``foxglove.CompressedImage`` back into the camera frame it was."""
    msg = json.loads(data)
    png = np.frombuffer(base64.b64decode(msg["data"]), dtype=np.uint8)
    bgr = cv2.imdecode(png, cv2.IMREAD_COLOR)
    if bgr is None:
        raise MessageError("recorded camera frame: the image does not decode")
    stamp = msg.get("hubot_stamp", msg["timestamp"]["sec"] + msg["timestamp"]["nsec"] * 1e-9)
    return CameraFrame(int(msg.get("hubot_frame", 0)), float(stamp), cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


def to_payload(kind: str, data: bytes) -> bytes:
    """A recorded message back into the exact Zenoh payload."""
    if kind == "camera":
        return decode_camera(data).encode()
    if kind == "json":
        return bytes(data)
    if kind == "text":
        return json.loads(data)["text"].encode("utf-8")
    return base64.b64decode(json.loads(data)["data"])


@dataclasses.dataclass
class Recorded:
    """One message of a recording: its key, payload kind, receive time (ns) and MCAP data."""

    topic: str
    kind: str
    log_time_ns: int
    data: bytes

    def json(self) -> dict:
        return json.loads(self.data)


def check_file(path: str | Path) -> Path:
    """Raise RecordingError with one line unless ``path`` is a complete MCAP file."""
    p = Path(path).expanduser()
    if not p.is_file():
        raise RecordingError(f"{p}: no such file")
    size = p.stat().st_size
    with p.open("rb") as fh:
        head = fh.read(len(MAGIC))
        if head != MAGIC:
            raise RecordingError(f"{p}: not an MCAP file (it does not start with the MCAP magic)")
        fh.seek(max(0, size - len(MAGIC)))
        if size < 2 * len(MAGIC) or fh.read(len(MAGIC)) != MAGIC:
            raise RecordingError(f"{p}: truncated MCAP ({size} bytes, no end marker): the recording was cut off")
    return p


def read(path: str | Path) -> Iterator[Recorded]:
    """Every message of a recording in log-time order; RecordingError on a bad file."""
    p = check_file(path)
    with p.open("rb") as fh:
        try:
            reader = make_reader(fh)
            for _schema, channel, message in reader.iter_messages(log_time_order=True):
                kind = channel.metadata.get("hubot_payload", "json" if channel.message_encoding == "json" else "bytes")
                yield Recorded(channel.topic, kind, message.log_time, message.data)
        except (McapError, ValueError, KeyError, EOFError) as err:
            raise RecordingError(f"{p}: damaged MCAP ({type(err).__name__}: {err})") from None
