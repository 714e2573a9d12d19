"""Play a planned arm trajectory on the servos: a trajectory source layered over another one.

The m configurations are spread evenly over the gesture's duration and interpolated
linearly in joint space, with a smooth approach from the pose the arm is in and a smooth
return to the base source's pose at the end. Speed limits are the servos' own.
"""
from __future__ import annotations

import threading

import numpy as np

from common.joints import ARM_JOINTS
from motion_cpu.actuation.servo_driver import TrajectorySource

APPROACH_S = 1.0
RETURN_S = 1.0


def _smooth(a: float) -> float:
    a = min(max(a, 0.0), 1.0)
    return a * a * (3.0 - 2.0 * a)


class Player:
    """Wraps a base source; ``play()`` overlays one arm's trajectory until it has been played."""

    def __init__(self, base: TrajectorySource) -> None:
        self.base = base
        self._lock = threading.Lock()
        self._clip: tuple[str, np.ndarray, float, float, dict[str, float]] | None = None

    def play(self, arm: str, trajectory_rad: np.ndarray, duration_s: float, now_s: float,
             current: dict[str, float]) -> float:
        """Start playing (replacing any clip in progress); returns when the clip will have ended (monotonic s)."""
        joints = ARM_JOINTS[arm]
        start = {n: current.get(n) for n in joints}
        with self._lock:
            self._clip = (arm, np.asarray(trajectory_rad, dtype=float), now_s, max(duration_s, 0.5), start)
        return now_s + APPROACH_S + max(duration_s, 0.5) + RETURN_S

    @property
    def playing(self) -> bool:
        with self._lock:
            return self._clip is not None

    def stop(self) -> None:
        with self._lock:
            self._clip = None

    def __call__(self, now_s: float) -> dict[str, float]:
        out = self.base(now_s)
        with self._lock:
            clip = self._clip
        if clip is None:
            return out
        arm, traj, t0, duration_s, start = clip
        joints = ARM_JOINTS[arm]
        t = now_s - t0
        if t < APPROACH_S:  # from where the arm was to the first configuration
            a = _smooth(t / APPROACH_S)
            q = {n: (start[n] if start[n] is not None else out[n]) * (1 - a) + traj[0, i] * a for i, n in enumerate(joints)}
        elif t < APPROACH_S + duration_s:  # through the m configurations
            s = (t - APPROACH_S) / duration_s * (len(traj) - 1)
            i = min(int(s), len(traj) - 2)
            f = s - i
            q = {n: traj[i, k] * (1 - f) + traj[i + 1, k] * f for k, n in enumerate(joints)}
        elif t < APPROACH_S + duration_s + RETURN_S:  # back to the base source's pose
            a = _smooth((t - APPROACH_S - duration_s) / RETURN_S)
            q = {n: traj[-1, k] * (1 - a) + out[n] * a for k, n in enumerate(joints)}
        else:
            with self._lock:
                if self._clip is clip:
                    self._clip = None
            return out
        out.update(q)
        return out
