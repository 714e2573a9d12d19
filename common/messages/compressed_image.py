"""A camera frame as a ``foxglove.CompressedImage`` (Protobuf, PNG): what the viewer shows and a recording holds.

PNG is lossless, and the frame's own 24-byte header (frame number, the f64 stamp: docs/keys.md)
rides in a private ancillary PNG chunk ``hbCf``, which image decoders skip, so a recorded frame
turns back into the exact payload it was. Encoding and decoding are written out here (three
fields of the wire format) so the sensing process reads recordings without the Foxglove SDK;
``tests/tools/test_view_translate.py`` checks the bytes against the SDK's own encoder.
"""
from __future__ import annotations

import math
import struct
import zlib

import cv2
import numpy as np

from common.errors import MessageError
from common.messages.camera import HEADER, CameraFrame

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: Ancillary (lower-case first letter), private (lower-case second), safe to copy: decoders ignore it.
HEADER_CHUNK = b"hbCf"
FRAME_ID = "head_camera"
# foxglove.CompressedImage field numbers: timestamp 1 (google.protobuf.Timestamp: seconds 1, nanos 2),
# data 2, format 3, frame_id 4.
_TIMESTAMP, _DATA, _FORMAT, _FRAME_ID = 1, 2, 3, 4


def stamp_parts(stamp_s: float) -> tuple[int, int]:
    """(sec, nsec) of a stamp in s; nsec within [0, 1e9)."""
    sec = math.floor(stamp_s)
    nsec = min(999_999_999, int(round((stamp_s - sec) * 1e9)))
    return sec, nsec


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        byte, n = n & 0x7F, n >> 7
        out.append(byte | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _field(number: int, value: bytes) -> bytes:
    return _varint(number << 3 | 2) + _varint(len(value)) + value


def read_fields(data: bytes) -> dict[int, list[bytes | int | float]]:
    """The fields of one Protobuf message: number -> values (varints int, fixed64/32 float, length-delimited bytes)."""
    out: dict[int, list[bytes | int | float]] = {}
    i, n = 0, len(data)

    def varint() -> int:
        nonlocal i
        shift = value = 0
        while True:
            if i >= n or shift > 63:
                raise MessageError("CompressedImage: truncated or malformed Protobuf varint")
            b = data[i]
            i += 1
            value |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80:
                return value
    while i < n:
        key = varint()
        number, wire = key >> 3, key & 7
        if wire == 0:
            out.setdefault(number, []).append(varint())
        elif wire == 2:
            size = varint()
            if i + size > n:
                raise MessageError("CompressedImage: a field runs past the end of the message")
            out.setdefault(number, []).append(bytes(data[i:i + size]))
            i += size
        elif wire in (1, 5):  # fixed64 / fixed32: read as double / float (the Foxglove schemas' numbers)
            size = 8 if wire == 1 else 4
            if i + size > n:
                raise MessageError("CompressedImage: a number runs past the end of the message")
            out.setdefault(number, []).append(struct.unpack_from("<d" if wire == 1 else "<f", data, i)[0])
            i += size
        else:
            raise MessageError(f"CompressedImage: unsupported Protobuf wire type {wire}")
    return out


def png_with_header(frame: CameraFrame) -> bytes:
    """The frame as PNG with its 24-byte camera header in an ``hbCf`` chunk after IHDR."""
    ok, png = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(frame.image), cv2.COLOR_RGB2BGR))
    if not ok:
        raise MessageError("camera frame: PNG encoding failed")
    png = png.tobytes()
    header = frame.encode()[:HEADER.size]
    chunk = struct.pack(">I", len(header)) + HEADER_CHUNK + header + \
        struct.pack(">I", zlib.crc32(HEADER_CHUNK + header) & 0xFFFFFFFF)
    ihdr_end = len(PNG_SIGNATURE) + 8 + 13 + 4
    return png[:ihdr_end] + chunk + png[ihdr_end:]


def encode(frame: CameraFrame, frame_id: str = FRAME_ID) -> bytes:
    """The frame as a ``foxglove.CompressedImage`` Protobuf message (timestamp = the frame's stamp)."""
    sec, nsec = stamp_parts(frame.stamp)
    if sec < 0:  # a Timestamp's seconds are unsigned here (and a negative varint would not end)
        raise MessageError(f"camera frame: stamp {frame.stamp} is before the epoch")
    ts = (_varint(1 << 3) + _varint(sec) if sec else b"") + (_varint(2 << 3) + _varint(nsec) if nsec else b"")
    return (_field(_TIMESTAMP, ts) + _field(_DATA, png_with_header(frame)) + _field(_FORMAT, b"png")
            + _field(_FRAME_ID, frame_id.encode()))


def _header_chunk(png: bytes) -> bytes | None:
    i = len(PNG_SIGNATURE)
    while i + 8 <= len(png):
        size, kind = struct.unpack_from(">I4s", png, i)
        if kind == HEADER_CHUNK:
            return png[i + 8:i + 8 + size]
        if kind in (b"IDAT", b"IEND"):
            return None
        i += 12 + size
    return None


def frame_number(data: bytes) -> int | None:
    """The camera frame number of an encoded image, from its header chunk alone (the PNG is not decoded)."""
    png = next((v for v in read_fields(data).get(_DATA, []) if isinstance(v, bytes)), b"")
    header = _header_chunk(png) if png.startswith(PNG_SIGNATURE) else None
    if header is None or len(header) != HEADER.size:
        return None
    return HEADER.unpack(header)[6]


def decode(data: bytes) -> CameraFrame:
    """A ``foxglove.CompressedImage`` back into the camera frame; the header chunk gives frame and stamp exactly."""
    fields = read_fields(data)
    png = next((v for v in fields.get(_DATA, []) if isinstance(v, bytes)), b"")
    bgr = cv2.imdecode(np.frombuffer(png, dtype=np.uint8), cv2.IMREAD_COLOR) if png else None
    if bgr is None:
        raise MessageError("CompressedImage: the image does not decode")
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    header = _header_chunk(png) if png.startswith(PNG_SIGNATURE) else None
    if header is not None and len(header) == HEADER.size:
        return CameraFrame.decode(header + rgb.tobytes())  # checks the header against the pixels
    ts = read_fields(next((v for v in fields.get(_TIMESTAMP, []) if isinstance(v, bytes)), b""))
    sec, nsec = (ts.get(1) or [0])[0], (ts.get(2) or [0])[0]
    return CameraFrame(0, float(sec) + float(nsec) * 1e-9, rgb)
