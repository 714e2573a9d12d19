"""Camera frames on hubot/sim/camera: a 24-byte little-endian header, then RGB pixels row by row.

Header: magic ``b"HBCF"``, version u8 (1), channels u8 (3), reserved u16, width u16,
height u16, frame u32, stamp f64 (capture time in seconds on the source's clock: sim time
for the simulation's camera, the wall clock or the video's own time for real sources).
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from common.errors import MessageError

MAGIC = b"HBCF"
VERSION = 1
HEADER = struct.Struct("<4sBBHHHId")
MAX_PIXELS = 1920 * 1080


@dataclass
class CameraFrame:
    """One RGB image (height, width, 3) uint8 with its frame number and time stamp."""

    frame: int
    stamp: float
    image: np.ndarray

    def encode(self) -> bytes:
        img = np.ascontiguousarray(self.image, dtype=np.uint8)
        if img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"camera image must be (h, w, 3), got {img.shape}")
        h, w, c = img.shape
        return HEADER.pack(MAGIC, VERSION, c, 0, w, h, self.frame, self.stamp) + img.tobytes()

    @classmethod
    def decode(cls, payload: bytes) -> "CameraFrame":
        """Parse a frame; raise MessageError naming what is wrong."""
        if not isinstance(payload, (bytes, bytearray, memoryview)):
            raise MessageError(f"CameraFrame: payload must be bytes, got {type(payload).__name__}")
        payload = bytes(payload)
        if len(payload) > HEADER.size + MAX_PIXELS * 3:
            raise MessageError(f"CameraFrame: payload of {len(payload)} bytes is larger than a {MAX_PIXELS}-pixel frame")
        if len(payload) < HEADER.size:
            raise MessageError(f"CameraFrame: {len(payload)} bytes is shorter than the {HEADER.size}-byte header")
        magic, version, channels, _, width, height, frame, stamp = HEADER.unpack_from(payload)
        if magic != MAGIC:
            raise MessageError(f"CameraFrame: bad magic {magic!r}, expected {MAGIC!r}")
        if version != VERSION:
            raise MessageError(f"CameraFrame: version {version} is not supported (expected {VERSION})")
        if channels != 3 or width == 0 or height == 0 or width * height > MAX_PIXELS:
            raise MessageError(f"CameraFrame: bad geometry {width}x{height}x{channels}")
        if not math.isfinite(stamp):
            raise MessageError(f"CameraFrame: stamp {stamp} is not a finite number")
        want = HEADER.size + width * height * channels
        if len(payload) != want:
            raise MessageError(f"CameraFrame: {len(payload)} bytes, expected {want} for {width}x{height}")
        image = np.frombuffer(payload, dtype=np.uint8, offset=HEADER.size).reshape(height, width, channels)
        return cls(frame=frame, stamp=stamp, image=image)
