"""Config section for the motion process's servo side and behaviour layer."""
from __future__ import annotations

from dataclasses import dataclass

from common.config import _fields as f

from common.modes import MODE_WORDS as MODES
DIAGNOSTICS = ("none", "wave")


@dataclass
class MotionConfig:
    """Start-up mode, the diagnostic motion and where learned knowledge lives."""

    mode: str = "auto"
    #: A clearly named test motion that exercises sensing-free parts of the chain.
    diagnostic: str = "none"
    #: Directory for the knowledge base and trial history (created if missing).
    data_dir: str = "~/.local/share/hubot"
    #: Period of hubot/motion/state publications (s); the queryable answers any time.
    state_period_s: float = 0.5
    #: The arm that reproduces what the person shows (the person's right hand -> this arm, mirrored).
    imitation_arm: str = "right"
    #: Rate of hubot/motion/head (the head's measured pan and tilt, sensing's prior for its memory); 0 = off (Hz).
    head_pose_rate_hz: float = 50.0

    def __post_init__(self) -> None:
        s = "motion"
        f.choice(s, "mode", self.mode, MODES)
        f.choice(s, "diagnostic", self.diagnostic, DIAGNOSTICS)
        f.text(s, "data_dir", self.data_dir)
        f.number(s, "state_period_s", self.state_period_s, lo=0.05, hi=60.0)
        f.choice(s, "imitation_arm", self.imitation_arm, ("right", "left"))
        f.number(s, "head_pose_rate_hz", self.head_pose_rate_hz, lo=0.0, hi=500.0)
