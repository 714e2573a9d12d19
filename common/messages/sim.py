"""Messages of the simulation: per-frame ground truth and the state queryable."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from common.messages._json import JsonMessage


@dataclass
class SimTruth(JsonMessage):
    """Ground truth (hubot/sim/truth): end-effector positions in the base frame, and the scene."""

    stamp: float
    sim_time_s: float
    #: {"right": [x, y, z], "left": [x, y, z]} in metres, base frame.
    end_effectors: dict[str, list[float]]
    joints: dict[str, float] = field(default_factory=dict)
    frame: int = -1
    #: {"u", "v", "visible"} of the glove in the camera image (frame ``frame``), when a person exists.
    glove: dict[str, Any] | None = None
    person_bbox: list[float] | None = None
    gesture: dict[str, Any] | None = None
    #: The person: {"state", "xy_m" (world, m), "bearing_rad" (+ left), "centroid_px" [u, v] of their
    #: pixels in frame ``frame`` (null when none show), "pixels"}; null without a person.
    person: dict[str, Any] | None = None


@dataclass
class SimState(JsonMessage):
    """Answer of hubot/sim/state: the servo bank and the physics loop."""

    sim_time_s: float
    real_time_factor: float
    estop: bool
    servos: dict[str, dict[str, Any]] = field(default_factory=dict)
    rejected_frames: int = 0
    frames_received: int = 0
    camera_frames: int = 0
    scene: dict[str, Any] = field(default_factory=dict)
    stamp: float = 0.0
