"""One arm's learned motion as the servos will be asked to play it: timed configurations, smoothed.

Between its configurations a clip is linear in joint space, which asks for an instant change
of velocity at every configuration; no servo can do that, and a trajectory generator that has
to would round each corner in its own way, joint by joint, so the hand's path would bend. So
the clip is smoothed once, by two passes of a moving average ``smoothing_s`` wide in all (a
triangular kernel: the velocity changes over ``smoothing_s``, the acceleration is bounded, the
jerk too). The smoothed clip starts at rest at the first configuration and ends at rest at the
last; it is ``smoothing_s`` longer than the configurations' span. The actuator path can then
follow it exactly wherever it fits the joint limits (``JointLimiter``'s pass-through).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from common.joints import ARM_JOINTS, BY_NAME
from motion_cpu.planning.kinematics import mirror_to_other_arm

#: Width of the smoothing kernel (s): two moving averages of half this width.
CLIP_SMOOTHING_S = 0.15
#: Time step of the smoothed table (s); the player samples it at the command rate.
TABLE_STEP_S = 0.005
#: A clip is slowed down (or planned smaller, ``ssga2.fit_to_limits``) until it asks at most this share
#: of any joint's speed, acceleration and jerk limit, so the actuator path follows it exactly.
LIMIT_SHARE = 0.8


def _half_box_steps(smoothing_s: float) -> int:
    """Each moving average spans 2 * h + 1 table steps; the two together bend a clip 2 * h steps early."""
    return int(round(smoothing_s / (4.0 * TABLE_STEP_S)))


def _box(q: np.ndarray, half: int) -> np.ndarray:
    """Centred moving average over 2 * half + 1 rows, the ends held."""
    padded = np.concatenate([np.repeat(q[:1], half, axis=0), q, np.repeat(q[-1:], half, axis=0)])
    c = np.cumsum(np.vstack([np.zeros((1, q.shape[1])), padded]), axis=0)
    return (c[2 * half + 1:] - c[:-2 * half - 1]) / (2 * half + 1)


@dataclass(frozen=True)
class Clip:
    """One arm's motion: ``trajectory_rad`` (m, 4) reached at ``times_s`` (m,) seconds from the start, smoothed."""

    arm: str
    trajectory_rad: np.ndarray
    times_s: np.ndarray
    smoothing_s: float = CLIP_SMOOTHING_S
    #: Already timed against the joints' limits (``planning/timing.py``): the player plays it as it is.
    timed: bool = field(default=False, compare=False)
    _table: np.ndarray = field(init=False, repr=False, compare=False)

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
        if not (np.isfinite(self.smoothing_s) and self.smoothing_s >= 0.0):
            raise ValueError(f"Clip.smoothing_s: {self.smoothing_s!r} is not a width >= 0")
        times = times - times[0]
        object.__setattr__(self, "trajectory_rad", traj)
        object.__setattr__(self, "times_s", times)
        half = _half_box_steps(self.smoothing_s)
        lead = self.lead_s
        nominal = np.arange(-lead, times[-1] + lead + TABLE_STEP_S / 2, TABLE_STEP_S)
        q = np.stack([np.interp(nominal, times, traj[:, k]) for k in range(4)], axis=-1)
        if half:
            q = _box(_box(q, half), half)
        q[0], q[-1] = traj[0], traj[-1]  # exact to rounding already; exact by construction
        object.__setattr__(self, "_table", q)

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
        """From leaving the first configuration to resting at the last (the configurations' span + 2 lead_s)."""
        return float((len(self._table) - 1) * TABLE_STEP_S)

    @property
    def lead_s(self) -> float:
        """How long before a configuration's time the smoothed clip starts to bend towards it (half the kernel)."""
        return float(2 * _half_box_steps(self.smoothing_s) * TABLE_STEP_S)

    @property
    def table(self) -> np.ndarray:
        """The smoothed joint positions (k, 4), one row every ``TABLE_STEP_S`` from 0 to ``duration_s``."""
        return self._table

    def at(self, t_s: float) -> np.ndarray:
        """The arm's 4 joint positions ``t_s`` after the clip's start (held at both ends)."""
        x = t_s / TABLE_STEP_S
        if x <= 0.0:
            return self._table[0].copy()
        i = int(x)
        if i >= len(self._table) - 1:
            return self._table[-1].copy()
        f = x - i
        return self._table[i] * (1.0 - f) + self._table[i + 1] * f

    def limit_ratios(self, share: float = LIMIT_SHARE) -> tuple[float, float, float]:
        """The most the clip asks of any joint's speed, acceleration and jerk, each as a share of ``share`` x limit."""
        joints = [BY_NAME[n] for n in ARM_JOINTS[self.arm]]
        limits = np.array([[j.max_velocity_rad_s, j.max_acceleration_rad_s2, j.max_jerk_rad_s3] for j in joints]) * share
        v = np.diff(self._table, axis=0) / TABLE_STEP_S
        a = np.diff(v, axis=0) / TABLE_STEP_S
        jerk = np.diff(a, axis=0) / TABLE_STEP_S
        peak = [float(np.max(np.abs(x) / limits[:, k])) if len(x) else 0.0 for k, x in enumerate((v, a, jerk))]
        return peak[0], peak[1], peak[2]

    def slowdown_for_limits(self, share: float = LIMIT_SHARE) -> float:
        """How much slower the clip must play to stay within ``share`` of every joint's limits (1.0: it fits).

        Playing slower keeps the shape and the shape of the speed profile; only the tempo changes.
        Speed scales with 1/f; acceleration and jerk between 1/f and 1/f^3 (at a corner the
        smoothing, which stays as wide, sets them), so each step assumes the slowest of those
        and is checked again on the slowed clip.
        """
        total, clip = 1.0, self
        for _ in range(6):
            v, a, j = clip.limit_ratios(share)
            factor = max(1.0, v, a, np.sqrt(j))
            if factor <= 1.0 + 1e-3:
                break
            total *= factor
            clip = self.slowed(total)
        return total

    def slowed(self, factor: float) -> "Clip":
        """The same clip played ``factor`` times slower."""
        return self if factor == 1.0 else Clip(self.arm, self.trajectory_rad, self.times_s * factor, self.smoothing_s,
                                               self.timed)

    def on_other_arm(self) -> "Clip":
        """The same motion mirrored through the body's sagittal plane onto the other arm."""
        other = "left" if self.arm == "right" else "right"
        return Clip(other, mirror_to_other_arm(self.trajectory_rad), self.times_s, self.smoothing_s, self.timed)
