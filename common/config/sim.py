"""Config section for the PyBullet Hubot (``hubot-sim``)."""
from __future__ import annotations

from dataclasses import dataclass

from common.config import _fields as f


@dataclass
class SimConfig:
    """Physics stepping, truth publishing and the head camera of the simulation."""

    physics_rate_hz: float = 240.0
    truth_rate_hz: float = 30.0
    camera_rate_hz: float = 30.0
    camera_width: int = 160
    camera_height: int = 120
    #: Horizontal field of view of the head camera (deg); the paper's CCD sees -30..30 deg.
    camera_fov_deg: float = 60.0
    #: Publish camera frames at all (off for pure servo tests).
    camera_enabled: bool = True
    #: Seed of everything random in the scene (person, gestures).
    seed: int = 0

    def __post_init__(self) -> None:
        s = "sim"
        f.number(s, "physics_rate_hz", self.physics_rate_hz, lo=50.0, hi=2000.0)
        f.number(s, "truth_rate_hz", self.truth_rate_hz, lo=1.0, hi=self.physics_rate_hz)
        f.number(s, "camera_rate_hz", self.camera_rate_hz, lo=1.0, hi=120.0)
        f.number(s, "camera_width", self.camera_width, lo=32, hi=1920, integer=True)
        f.number(s, "camera_height", self.camera_height, lo=24, hi=1080, integer=True)
        f.number(s, "camera_fov_deg", self.camera_fov_deg, lo=10.0, hi=120.0)
        f.bool_(s, "camera_enabled", self.camera_enabled)
        f.number(s, "seed", self.seed, lo=0, integer=True)
