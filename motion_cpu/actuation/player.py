"""Play learned arm motions: a ``Clip`` per arm, claimed on the arbiter, timed like the demonstration.

Each clip (``motion_cpu/planning/clip.py``: timed configurations) is timed along its joint path
against the joints' limits, as near the demonstrated tempo as they allow (``planning/timing.py``,
TOPP-RA), smoothed; it first approaches its first configuration from where the arm is, then plays, holds the last one briefly and frees the
arm, which the trajectory generator then brings back to rest. A clip may start later than
the others (a phase offset for both-arm answers).
"""
from __future__ import annotations

import threading
import time
from typing import Callable, Mapping

from common.joints import ARM_JOINTS, BY_NAME
from motion_cpu.actuation.arbiter import ARM_CHANNEL, Arbiter
from motion_cpu.planning.clip import Clip
from motion_cpu.planning.timing import time_clip

__all__ = ["Player", "approach_time_s"]

#: Shortest approach to a clip's first configuration, and the share of a joint's speed limit used.
MIN_APPROACH_S = 0.5
APPROACH_SPEED_SHARE = 0.5
#: Added to the command stream's own time to the first configuration: the servos settle.
APPROACH_SETTLE_S = 0.1
#: The last configuration is held this long before the arm is freed.
HOLD_END_S = 0.3


def approach_time_s(start: Mapping[str, float | None], goal: Mapping[str, float]) -> float:
    """Time to reach ``goal`` from ``start`` at a share of each joint's speed limit."""
    t = MIN_APPROACH_S
    for name, value in goal.items():
        current = start.get(name)
        if current is not None:
            t = max(t, abs(value - current) / (APPROACH_SPEED_SHARE * BY_NAME[name].max_velocity_rad_s))
    return t


class Player:
    """Plays clips on the arm channels of an arbiter under one owner name.

    ``time_to_reach`` (the servo driver's) tells how long the command stream needs to come to rest
    at a clip's first configuration from where it is: an arm still returning from the last clip
    must stop first. The approach lasts at least that long, so the clip starts where it begins.
    """

    def __init__(self, arbiter: Arbiter, measured: Callable[[], Mapping[str, float | None]],
                 time_to_reach: Callable[[Mapping[str, float]], float] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.arbiter, self._measured, self._time_to_reach = arbiter, measured, time_to_reach
        self._clock = clock
        self._lock = threading.Lock()
        self._ends: dict[str, tuple[str, float]] = {}  # arm -> (owner, end time)
        #: How long the last ``play`` spent approaching the clips' first configurations (s).
        self.last_approach_s = 0.0
        #: How much longer than demonstrated the last ``play`` runs to stay within the joint limits.
        self.last_slowdown = 1.0
        #: The timing of each clip of the last ``play`` (``planning.timing.Timing``) and the clips as played.
        self.last_timing: list = []
        self.last_clips: list[Clip] = []

    def play(self, owner: str, clips: list[tuple[Clip, float]], now_s: float) -> float:
        """Play each (clip, delay_s) on its arm; returns when the last one ends (monotonic s)."""
        began_s = self._clock()
        measured = self._measured()
        # Each clip is timed along its joint path against the joints' limits, as near the demonstrated
        # tempo as they allow (``planning/timing.py``); the delays stretch like the slowest clip, so
        # phases stay as planned. Whatever still asks too much is slowed as a whole (the last check).
        # A clip timed already (an answer: its motion was timed once, when learned or first recognised)
        # plays as it is.
        timed = [None if c.timed else time_clip(c) for c, _ in clips]
        played = [c if t is None else t.clip for t, (c, _) in zip(timed, clips)]
        stretch = max(p.duration_s / c.duration_s for p, (c, _) in zip(played, clips))
        clips = [(p, d * stretch) for p, (_, d) in zip(played, clips)]
        slowdown = max(c.slowdown_for_limits() for c, _ in clips)
        clips = [(c.slowed(slowdown), d * slowdown) for c, d in clips]
        self.last_slowdown = stretch * slowdown
        self.last_timing = [t for t in timed if t is not None]
        #: The clips as played (timed, smoothed): their ``duration_s`` is how long each arm moves.
        self.last_clips = [c for c, _ in clips]
        # One approach for all, so clips without a delay start together (same phase).
        approach_s = 0.0
        for c, _ in clips:
            first = dict(zip(ARM_JOINTS[c.arm], c.trajectory_rad[0].tolist()))
            approach_s = max(approach_s, approach_time_s(measured, first))
            if self._time_to_reach is not None:
                approach_s = max(approach_s, self._time_to_reach(first) + APPROACH_SETTLE_S)
        self.last_approach_s = approach_s
        # The time spent timing the clips (tens of ms; more on a loaded machine) must not come out of
        # the approach: the arm would start the clip before it reached the first configuration.
        now_s += max(0.0, self._clock() - began_s)
        end_all = now_s
        for clip, delay_s in clips:
            joints = ARM_JOINTS[clip.arm]
            t_start = now_s + approach_s + max(delay_s, 0.0)
            t_end = t_start + clip.duration_s + HOLD_END_S
            self.arbiter.claim(owner, ARM_CHANNEL[clip.arm], self._request(clip, joints, t_start))
            with self._lock:
                self._ends[clip.arm] = (owner, t_end)
            end_all = max(end_all, t_end)
        return end_all

    @staticmethod
    def _request(clip: Clip, joints: tuple[str, ...], t_start: float):
        def request(now_s: float) -> dict[str, float]:
            return dict(zip(joints, clip.at(now_s - t_start).tolist()))
        return request

    def tick(self, now_s: float) -> None:
        """Free the arms whose clips have ended."""
        with self._lock:
            done = [(arm, owner) for arm, (owner, end) in self._ends.items() if now_s >= end]
            for arm, _ in done:
                del self._ends[arm]
        for arm, owner in done:
            self.arbiter.release(owner, (ARM_CHANNEL[arm],))

    def playing(self, now_s: float) -> bool:
        with self._lock:
            return any(now_s < end for _, end in self._ends.values())

    def stop(self) -> None:
        """Stop every clip: the arms are freed and the trajectory generator blends them to rest."""
        with self._lock:
            ends, self._ends = self._ends, {}
        for arm, (owner, _) in ends.items():
            self.arbiter.release(owner, (ARM_CHANNEL[arm],))
