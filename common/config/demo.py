"""Config section for ``hubot demo``: how long the story may run and what its report's video holds."""
from __future__ import annotations

from dataclasses import dataclass, field

from common.config import _fields as f


@dataclass
class DemoConfig:
    """Time limits of ``hubot demo`` and the size of the report's video."""

    #: Time limit of a full demo (s), report included; ``--duration-s`` overrides it.
    duration_s: float = 300.0
    #: Time limit of ``hubot demo --quick`` (s).
    quick_duration_s: float = 90.0
    #: The gestures ``--quick`` shows when ``--gestures`` is not given (library names).
    quick_gestures: list[str] = field(default_factory=lambda: ["circle_cw", "circle_ccw", "wave"])
    #: Of the time limit, this much is kept for stopping the stack and building the report (s).
    report_reserve_s: float = 35.0
    #: After the last motion the story needed has played, wait this long before stopping (s).
    settle_s: float = 0.5
    #: Under ``--mode auto`` the demo's person walks in this long after the sim starts (sets
    #: ``sim.person_enter_s``): the robot has looked at the room first, as in the paper's story. 0:
    #: there from the start, when sensing may first see them standing and learn them into its memory.
    person_enter_s: float = 6.0
    #: The report's MP4: frames per second, longest length (s), and the size of each of its two panes (px).
    video_fps: int = 15
    video_max_s: float = 30.0
    video_width: int = 320
    video_height: int = 240

    def __post_init__(self) -> None:
        s = "demo"
        f.number(s, "duration_s", self.duration_s, lo=10.0, hi=86400.0)
        f.number(s, "quick_duration_s", self.quick_duration_s, lo=10.0, hi=86400.0)
        if not isinstance(self.quick_gestures, list) or not self.quick_gestures or \
                not all(isinstance(g, str) and g for g in self.quick_gestures):
            f.fail(s, "quick_gestures", self.quick_gestures, "must be a non-empty list of gesture names")
        f.number(s, "report_reserve_s", self.report_reserve_s, lo=0.0, hi=3600.0)
        f.number(s, "settle_s", self.settle_s, lo=0.0, hi=60.0)
        f.number(s, "person_enter_s", self.person_enter_s, lo=0.0, hi=600.0)
        f.number(s, "video_fps", self.video_fps, lo=1, hi=30, integer=True)
        f.number(s, "video_max_s", self.video_max_s, lo=0.0, hi=600.0)
        # H.264 in yuv420p wants even sizes; 16 keeps ffmpeg from resizing.
        for key in ("video_width", "video_height"):
            value = getattr(self, key)
            f.number(s, key, value, lo=64, hi=1920, integer=True)
            if value % 16:
                f.fail(s, key, value, "must be a multiple of 16")
