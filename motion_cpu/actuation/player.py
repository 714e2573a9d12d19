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
#: The last configuration is held this long before the arm is freed.
HOLD_END_S = 0.3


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
    """Plays clips on the arm channels of an arbiter under one owner name."""

    def __init__(self, arbiter: Arbiter, measured: Callable[[], Mapping[str, float | None]]) -> None:
        self.arbiter, self._measured = arbiter, measured
        self._lock = threading.Lock()
        self._ends: dict[str, tuple[str, float]] = {}  # arm -> (owner, end time)

    def play(self, owner: str, clips: list[tuple[Clip, float]], now_s: float) -> float:
        """Play each (clip, delay_s) on its arm; returns when the last one ends (monotonic s)."""
        measured = self._measured()
        end_all = now_s
        for clip, delay_s in clips:
            joints = ARM_JOINTS[clip.arm]
            first = dict(zip(joints, clip.trajectory_rad[0]))
            t_start = now_s + approach_time_s(measured, first) + max(delay_s, 0.0)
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
