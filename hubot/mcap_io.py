"""The MCAP layout of a recorded session: one channel per Zenoh key, and the codec both ways.

Camera frames become ``foxglove.CompressedImage`` (PNG, lossless; Protobuf since recording
version 2, on the viewer's ``/camera`` topic, JSON before), so Foxglove and Rerun show them as
images; JSON payloads keep their own text under a JSON schema named after the message class; bare
words (mode, e-stop) become ``{"text": ...}``. Channel metadata ``hubot_payload`` says how to turn
a message back into the payload and ``hubot_key`` which Zenoh key it came from (when the topic is
not the key); ``view`` channels are what the live viewer shows (``hubot/view/``), derived, not replayed.
Messages are read chunk by chunk, so a damaged chunk is named and the rest still read.
"""
from __future__ import annotations

import base64
import dataclasses
import heapq
import io
import json
import time
from pathlib import Path
from typing import Callable, Iterator

import cv2
import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk

from common.errors import HubotError, MessageError
from common.messages import (CameraFrame, Event, HandSample, HumanObservation, MotionState, SensingState, SimState,
                             SimTruth)
from common.messages import compressed_image

MAGIC = b"\x89MCAP0\r\n"
PROFILE = "hubot"
LIBRARY = "hubot-record"
#: Version of the recording layout: 1 wrote camera frames as JSON on the key's topic; 2 as Protobuf on
#: ``/camera`` with the viewer's channels beside them. Written as MCAP metadata ``hubot``.
RECORDING_VERSION = 2
METADATA_NAME = "hubot"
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
    """A recorded ``foxglove.CompressedImage`` (Protobuf, or version 1's JSON) back into the camera frame it was."""
    if not bytes(data[:1]) == b"{":
        return compressed_image.decode(data)
    msg = json.loads(data)
    png = np.frombuffer(base64.b64decode(msg["data"]), dtype=np.uint8)
    bgr = cv2.imdecode(png, cv2.IMREAD_COLOR)
    if bgr is None:
        raise MessageError("recorded camera frame: the image does not decode")
    stamp = msg.get("hubot_stamp", msg["timestamp"]["sec"] + msg["timestamp"]["nsec"] * 1e-9)
    return CameraFrame(int(msg.get("hubot_frame", 0)), float(stamp), cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


def camera_frame_number(data: bytes) -> int | None:
    """The frame number of a recorded camera message (either version), without decoding the image."""
    if bytes(data[:1]) == b"{":
        frame = json.loads(data).get("hubot_frame")
        return None if frame is None else int(frame)
    try:
        return compressed_image.frame_number(data)
    except MessageError:
        return None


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


class DamagedChunk(RecordingError):
    """One chunk of a recording does not decompress or fails its CRC: the rest can still be read."""


def check_file(path: str | Path) -> Path:
    """Raise RecordingError with one line unless ``path`` is a complete MCAP file."""
    p = Path(path).expanduser()
    if p.is_dir():
        raise RecordingError(f"{p}: is a directory, not an MCAP file (give the recording inside it, e.g. "
                             f"{p / 'session.mcap'})")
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


def _when(t_ns: int) -> str:
    return time.strftime("%H:%M:%S", time.localtime(t_ns / 1e9))


def recording_version(reader) -> int:
    """The layout version a recording says it has (1 when it says none: written before versions)."""
    for meta in reader.iter_metadata():
        if meta.name == METADATA_NAME and "recording_version" in meta.metadata:
            try:
                return int(meta.metadata["recording_version"])
            except ValueError:
                return -1
    return 1


def read(path: str | Path, *, on_damage: Callable[[DamagedChunk], None] | None = None,
         include_view: bool = False) -> Iterator[Recorded]:
    """Every message of a recording in log-time order; RecordingError (one line) on a bad file.

    A damaged chunk raises DamagedChunk naming it, or, with ``on_damage``, is reported there and
    skipped: the messages of every other chunk still come. ``include_view``: also the viewer's
    derived channels (kind ``view``), which replay and the report do not need.
    """
    p = check_file(path)
    with p.open("rb") as fh:
        try:
            reader = make_reader(fh)
            summary = reader.get_summary()
            version = recording_version(reader)
        except (McapError, ValueError, KeyError, EOFError) as err:
            raise RecordingError(f"{p}: damaged MCAP ({type(err).__name__}: {err})") from None
        if not 1 <= version <= RECORDING_VERSION:
            raise RecordingError(f"{p}: written by a newer hubot (recording version {version}); this hubot reads "
                                 f"versions 1-{RECORDING_VERSION}")
        if summary is None:
            raise RecordingError(f"{p}: damaged MCAP (it has no summary section)")

        def wanted(channel) -> tuple[str, str] | None:
            kind = channel.metadata.get("hubot_payload", "json" if channel.message_encoding == "json" else "bytes")
            if kind == "view" and not include_view:
                return None
            return channel.metadata.get("hubot_key", channel.topic), kind

        channels = {cid: wanted(c) for cid, c in summary.channels.items()}
        # Read in time order; a chunk is named by its place in the file (chunk 1 is the first after the header).
        place = {c.chunk_start_offset: i for i, c in enumerate(sorted(summary.chunk_indexes,
                                                                       key=lambda c: c.chunk_start_offset), 1)}
        chunks = sorted(summary.chunk_indexes, key=lambda c: (c.message_start_time, c.chunk_start_offset))
        heap: list[tuple[int, int, int, Recorded]] = []
        seq = 0
        for index in chunks:
            number = place[index.chunk_start_offset]
            while heap and heap[0][0] < index.message_start_time:  # nothing later can come before these
                yield heapq.heappop(heap)[3]
            try:
                fh.seek(index.chunk_start_offset + 1 + 8, io.SEEK_SET)
                records = breakup_chunk(Chunk.read(ReadDataStream(fh)), validate_crc=True)
            except Exception as err:  # zstd, CRC, a cut record: whatever the damage, it is this chunk's
                damage = DamagedChunk(
                    f"{p}: chunk {number} of {len(chunks)} is damaged (at byte {index.chunk_start_offset}, "
                    f"{index.chunk_length} bytes, messages {_when(index.message_start_time)}-"
                    f"{_when(index.message_end_time)}): {type(err).__name__}: {str(err)[:120]}")
                if on_damage is None:
                    raise damage from None
                on_damage(damage)
                continue
            for record in records:
                if isinstance(record, Message) and channels.get(record.channel_id):
                    topic, kind = channels[record.channel_id]
                    heapq.heappush(heap, (record.log_time, number, seq, Recorded(topic, kind, record.log_time,
                                                                                record.data)))
                    seq += 1
        while heap:
            yield heapq.heappop(heap)[3]


def verify(path: str | Path) -> None:
    """Read every chunk of a recording once; RecordingError naming the first bad one (before anything is published)."""
    for _ in read(path, include_view=True):
        pass
