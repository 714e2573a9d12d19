"""The Zenoh key space, under a configurable prefix (default ``hubot``). See docs/keys.md."""
from __future__ import annotations

from dataclasses import dataclass

PROCESSES = ("sim", "sensing", "motion", "canbus")


@dataclass(frozen=True)
class KeySpace:
    """Every key the processes use, built from one prefix."""

    prefix: str = "hubot"

    def _k(self, suffix: str) -> str:
        return f"{self.prefix}/{suffix}"

    @property
    def motion_mode(self) -> str:
        """Put a bare word: search, interaction, imitation, auto."""
        return self._k("motion/mode")

    @property
    def motion_state(self) -> str:
        """Queryable (and published): JSON with mode, behaviour, estop, joints."""
        return self._k("motion/state")

    @property
    def motion_events(self) -> str:
        """JSON events: mode changes, rejected commands, peers lost."""
        return self._k("motion/events")

    @property
    def motion_estop(self) -> str:
        """Put ``engage`` or ``release``."""
        return self._k("motion/estop")

    @property
    def motion_head(self) -> str:
        """JSON HeadPose: the head's measured pan and tilt, at ``motion.head_pose_rate_hz``."""
        return self._k("motion/head")

    @property
    def sensing_human(self) -> str:
        return self._k("sensing/human")

    @property
    def sensing_hand(self) -> str:
        return self._k("sensing/hand")

    @property
    def sensing_state(self) -> str:
        return self._k("sensing/state")

    @property
    def sensing_debug(self) -> str:
        """Debug overlay frames (off by default), same binary layout as camera frames."""
        return self._k("sensing/debug")

    @property
    def sim_camera(self) -> str:
        return self._k("sim/camera")

    @property
    def sim_truth(self) -> str:
        return self._k("sim/truth")

    @property
    def sim_state(self) -> str:
        return self._k("sim/state")

    def alive(self, process: str) -> str:
        """Liveliness token of one process."""
        return self._k(f"alive/{process}")

    @property
    def alive_all(self) -> str:
        return self._k("alive/*")

    def process_of(self, alive_key: str) -> str:
        """The process name in a liveliness key (``hubot/alive/motion`` -> ``motion``)."""
        return str(alive_key).rsplit("/", 1)[-1]
