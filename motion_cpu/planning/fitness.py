"""The trajectory fitness of SSGA-2, eq. (7), evaluated for a batch of candidates at once."""
from __future__ import annotations

import numpy as np

from common.errors import HubotError
from motion_cpu.planning import kinematics


class PlanError(HubotError):
    """Bad arguments to the trajectory planner (targets, initial trajectory, budget)."""


class TrajectoryFitness:
    """f = f_p + eta * f_d (eq. 7) for candidates (B, m, 4) against targets (m, 3); lower is better.

    f_p is the sum over the m configurations of the end-effector's distance to its target (m);
    f_d the sum of squared joint differences between consecutive configurations (rad^2),
    starting from ``start_rad`` when one is given (the arm's configuration before the motion).
    """

    def __init__(self, targets_m: np.ndarray, arm: str, eta: float, start_rad: np.ndarray | None = None):
        self.targets_m = np.asarray(targets_m, dtype=float)
        if self.targets_m.ndim != 2 or self.targets_m.shape[1] != 3 or len(self.targets_m) < 1 \
                or not np.all(np.isfinite(self.targets_m)):
            raise PlanError(f"targets must be a finite array (m, 3) in metres, got shape {self.targets_m.shape}")
        self.arm = arm
        self.eta = float(eta)
        self.start_rad = None if start_rad is None else np.asarray(start_rad, dtype=float).reshape(4)

    @property
    def m(self) -> int:
        """Number of intermediate configurations."""
        return len(self.targets_m)

    def terms(self, thetas_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(f_p, f_d) for candidates (..., m, 4): position term in m, motion term in rad^2."""
        pos = kinematics.forward(self.arm, thetas_rad)
        f_p = np.linalg.norm(pos - self.targets_m, axis=-1).sum(axis=-1)
        steps = np.diff(thetas_rad, axis=-2)
        f_d = np.einsum("...kj,...kj->...", steps, steps)
        if self.start_rad is not None:
            first = thetas_rad[..., 0, :] - self.start_rad
            f_d = f_d + np.einsum("...j,...j->...", first, first)
        return f_p, f_d

    def __call__(self, thetas_rad: np.ndarray) -> np.ndarray:
        """Eq. (7): f = f_p + eta * f_d for each candidate."""
        f_p, f_d = self.terms(thetas_rad)
        return f_p + self.eta * f_d

    def errors_m(self, trajectory_rad: np.ndarray) -> np.ndarray:
        """End-effector distance to each target (m,) in metres."""
        return np.linalg.norm(kinematics.forward(self.arm, trajectory_rad) - self.targets_m, axis=-1)
