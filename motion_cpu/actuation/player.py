"""Play learned arm motions: a ``Clip`` per arm, claimed on the arbiter, timed like the demonstration.

Each clip first approaches its first configuration from where the arm is, then passes
through its timed configurations (linear in joint space between them), holds the last one
briefly and frees the arm, which the trajectory generator then brings back to rest. A clip
may start later than the others (a phase offset for both-arm answers).
"""
from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from common.joints import ARM_JOINTS, BY_NAME
from motion_cpu.actuation.arbiter import ARM_CHANNEL, Arbiter

#: Shortest approach to a clip's first configuration, and the share of a joint's speed limit used.
MIN_APPROACH_S = 0.5
APPROACH_SPEED_SHARE = 0.5
#: Added to the command stream's own time to the first configuration: the servos settle.
APPROACH_SETTLE_S = 0.1
#: The last configuration is held this long before the arm is freed.
HOLD_END_S = 0.3
#: A clip is slowed down until it asks at most this share of any joint's speed and acceleration limit,
#: so the trajectory generator can follow it closely (past the limits it would cut corners).
LIMIT_SHARE = 0.8


@dataclass(frozen=True)
class Clip:
    """One arm's motion: ``trajectory_rad`` (m, 4) reached at ``times_s`` (m,) seconds from the start."""

    arm: str
    trajectory_rad: np.ndarray
    times_s: np.ndarray

    def __post_init__(self) -> None:
        traj = np.asarray(self.trajectory_rad, dtype=float)
        times = np.asarray(self.times_s, dtype=float)
        if self.arm not in ARM_JOINTS:
            raise ValueError(f"Clip.arm: {self.arm!r} is not an arm")
        if traj.ndim != 2 or traj.shape[1] != 4 or len(traj) < 2:
            raise ValueError(f"Clip.trajectory_rad: shape {traj.shape}, expected (m>=2, 4)")
        if times.shape != (len(traj),) or not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise ValueError("Clip.times_s: one strictly increasing finite time per configuration")
        if not np.all(np.isfinite(traj)):
            raise ValueError("Clip.trajectory_rad: not finite")
        object.__setattr__(self, "trajectory_rad", traj)
        object.__setattr__(self, "times_s", times - times[0])

    @classmethod
    def spread(cls, arm: str, trajectory_rad: np.ndarray, duration_s: float) -> "Clip":
        """An untimed trajectory spread evenly over ``duration_s``."""
        traj = np.asarray(trajectory_rad, dtype=float)
        return cls(arm, traj, np.linspace(0.0, max(duration_s, 0.5), len(traj)))

    @classmethod
    def of(cls, arm: str, trajectory_rad: np.ndarray, times_s: np.ndarray | None, duration_s: float) -> "Clip":
        """A clip from a plan or a stored motion: timed when times are known, spread otherwise."""
        if times_s is None or len(times_s) != len(trajectory_rad):
            return cls.spread(arm, trajectory_rad, duration_s)
        return cls(arm, trajectory_rad, times_s)

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])

    def at(self, t_s: float) -> np.ndarray:
        """The arm's 4 joint positions ``t_s`` after the clip's start (held at both ends)."""
        return np.array([np.interp(t_s, self.times_s, self.trajectory_rad[:, k]) for k in range(4)])

    def slowdown_for_limits(self, share: float = LIMIT_SHARE) -> float:
        """How much slower the clip must play for each joint to stay within ``share`` of its speed and
        acceleration limits (1.0: it fits as it is). Playing it uniformly slower keeps its shape and
        the shape of its speed profile; only the tempo changes."""
        dt = np.diff(self.times_s)
        joints = [BY_NAME[n] for n in ARM_JOINTS[self.arm]]
        vmax = np.array([j.max_velocity_rad_s for j in joints]) * share
        amax = np.array([j.max_acceleration_rad_s2 for j in joints]) * share
        v = np.diff(self.trajectory_rad, axis=0) / dt[:, None]
        factor = float(np.max(np.abs(v) / vmax))
        if len(v) > 1:
            a = np.diff(v, axis=0) / ((dt[1:] + dt[:-1]) / 2)[:, None]
            factor = max(factor, float(np.sqrt(np.max(np.abs(a) / amax))))  # a scales with 1/s^2
        return max(1.0, factor)

    def slowed(self, factor: float) -> "Clip":
        """The same clip played ``factor`` times slower."""
        return self if factor == 1.0 else Clip(self.arm, self.trajectory_rad, self.times_s * factor)

    def on_other_arm(self) -> "Clip":
        """The same motion mirrored through the body's sagittal plane onto the other arm."""
        from motion_cpu.planning.kinematics import mirror_to_other_arm
        other = "left" if self.arm == "right" else "right"
        return Clip(other, mirror_to_other_arm(self.trajectory_rad), self.times_s)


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
                 time_to_reach: Callable[[Mapping[str, float]], float] | None = None) -> None:
        self.arbiter, self._measured, self._time_to_reach = arbiter, measured, time_to_reach
        self._lock = threading.Lock()
        self._ends: dict[str, tuple[str, float]] = {}  # arm -> (owner, end time)
        #: How long the last ``play`` spent approaching the clips' first configurations (s).
        self.last_approach_s = 0.0
        #: How much slower than demonstrated the last ``play`` runs to stay within the joint limits.
        self.last_slowdown = 1.0

    def play(self, owner: str, clips: list[tuple[Clip, float]], now_s: float) -> float:
        """Play each (clip, delay_s) on its arm; returns when the last one ends (monotonic s)."""
        measured = self._measured()
        # Slow the whole set alike where a clip asks too much of a joint, so phases stay as planned.
        slowdown = max(c.slowdown_for_limits() for c, _ in clips)
        clips = [(c.slowed(slowdown), d * slowdown) for c, d in clips]
        self.last_slowdown = slowdown
        # One approach for all, so clips without a delay start together (same phase).
        approach_s = 0.0
        for c, _ in clips:
            first = dict(zip(ARM_JOINTS[c.arm], c.trajectory_rad[0].tolist()))
            approach_s = max(approach_s, approach_time_s(measured, first))
            if self._time_to_reach is not None:
                approach_s = max(approach_s, self._time_to_reach(first) + APPROACH_SETTLE_S)
        self.last_approach_s = approach_s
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
