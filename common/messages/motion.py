"""Messages of the motion process: the mode word, the e-stop word, state, events and the head pose."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, ClassVar

from common.errors import MessageError
from common.messages._json import JsonMessage

from common.modes import MODE_WORDS as MODES
ESTOP_WORDS = ("engage", "release")


def _word(payload: bytes | str, allowed: tuple[str, ...], what: str) -> str:
    """Decode a bare-word payload (surrounding white space and quotes allowed)."""
    if isinstance(payload, (bytes, bytearray, memoryview)):
        if len(payload) > 64:
            raise MessageError(f"{what}: payload of {len(payload)} bytes is not a single word")
        try:
            payload = bytes(payload).decode("utf-8")
        except UnicodeDecodeError:
            raise MessageError(f"{what}: payload is not UTF-8 text") from None
    elif not isinstance(payload, str):
        raise MessageError(f"{what}: payload must be bytes or text, got {type(payload).__name__}")
    elif len(payload) > 64:
        raise MessageError(f"{what}: payload of {len(payload)} characters is not a single word")
    word = payload.strip().strip('"').strip().lower()
    if word not in allowed:
        raise MessageError(f"{what}: {payload!r} is not one of {', '.join(allowed)}")
    return word


def parse_mode(payload: bytes | str) -> str:
    """The mode word put on hubot/motion/mode."""
    return _word(payload, MODES, "mode")


def parse_estop(payload: bytes | str) -> str:
    """The word put on hubot/motion/estop."""
    return _word(payload, ESTOP_WORDS, "estop")


@dataclass
class HeadPose(JsonMessage):
    """The head's measured pan and tilt (hubot/motion/head), from its servos' states: where the camera looks."""

    pan_rad: float
    tilt_rad: float
    #: The base's turn since motion started, from the wheels' measured speeds (rad, + left); wraps at +-pi.
    base_yaw_rad: float = 0.0
    #: How old the older of the two servo states was when this was sent (s).
    age_s: float = 0.0
    stamp: float = field(default_factory=time.time)

    #: Anything further out than this is not a head pose (rad).
    LIMIT_RAD: ClassVar[float] = math.pi

    def validate(self) -> None:
        for name in ("pan_rad", "tilt_rad", "base_yaw_rad"):
            if abs(getattr(self, name)) > self.LIMIT_RAD:
                raise MessageError(f"HeadPose: {name}={getattr(self, name)} is beyond +-pi")
        if not 0.0 <= self.age_s <= 60.0:
            raise MessageError(f"HeadPose: age_s={self.age_s} is not within [0, 60] s")


@dataclass
class Event(JsonMessage):
    """Something the motion process wants an operator to see."""

    type: str
    detail: dict[str, Any] = field(default_factory=dict)
    stamp: float = field(default_factory=time.time)


@dataclass
class MotionState(JsonMessage):
    """Answer of the hubot/motion/state queryable."""

    mode: str
    behaviour: str
    estop: bool
    diagnostic: str = "none"
    #: Per joint: node, position_rad, velocity_rad_s, holding, alive, estop.
    joints: dict[str, dict[str, Any]] = field(default_factory=dict)
    servos_alive: int = 0
    servos_total: int = 0
    peers: list[str] = field(default_factory=list)
    rejected_messages: int = 0
    rejected_frames: int = 0
    #: Imitative learning: trials, nodes used, gestures seen and skipped, the last trial.
    learning: dict[str, Any] = field(default_factory=dict)
    #: The behaviour coordinator: why this behaviour runs, holds, channel owners, search and interaction.
    coordination: dict[str, Any] = field(default_factory=dict)
    #: The two wheels, like ``joints`` (velocities in rad/s).
    wheels: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: The CAN side: controller session, foreign and forged frames, safe hold, refused targets.
    bus: dict[str, Any] = field(default_factory=dict)
    stamp: float = 0.0

    def validate(self) -> None:
        if self.mode not in MODES:
            raise MessageError(f"MotionState.mode: {self.mode!r} is not a mode")
