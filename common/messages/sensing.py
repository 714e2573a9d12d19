"""Messages of the sensing process: the person found, the glove found, and its state."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from common.errors import MessageError
from common.messages._json import JsonMessage


@dataclass
class HumanObservation(JsonMessage):
    """Human search result for one frame (hubot/sensing/human). Boxes are [x, y, w, h] in pixels."""

    frame: int
    stamp: float
    detected: bool
    bbox: list[float] | None = None
    centroid: list[float] | None = None
    FIXED_LENGTHS = {"bbox": 4, "centroid": 2}

    def validate(self) -> None:
        if self.detected and (self.bbox is None or self.centroid is None):
            raise MessageError("HumanObservation: detected=true needs bbox and centroid")


@dataclass
class HandSample(JsonMessage):
    """Glove centre G(t) for one frame (hubot/sensing/hand), in pixels; u right, v down."""

    frame: int
    stamp: float
    found: bool
    u: float | None = None
    v: float | None = None
    score: float = 0.0
    width: int = 160
    height: int = 120
    #: Half-side of SSGA-1's best template (px of this frame), when the glove was found; absent from older senders.
    r_px: float | None = None

    def validate(self) -> None:
        if self.found and (self.u is None or self.v is None):
            raise MessageError("HandSample: found=true needs u and v")
        if self.width <= 0 or self.height <= 0:
            raise MessageError("HandSample: width and height must be positive")
        if self.r_px is not None and not 0.0 <= self.r_px <= max(self.width, self.height):
            raise MessageError(f"HandSample: r_px={self.r_px} is not within [0, image size]")


@dataclass
class SensingState(JsonMessage):
    """Answer of hubot/sensing/state: throughput, per-stage time, drops."""

    camera: str
    camera_ok: bool
    frames: int = 0
    fps: float = 0.0
    drops: int = 0
    stage_ms: dict[str, float] = field(default_factory=dict)
    rejected_messages: int = 0
    detail: dict[str, Any] = field(default_factory=dict)
    stamp: float = 0.0
