"""SSGA-2's local optimiser: damped Gauss-Newton on eq. (7) with the FK's analytic Jacobian.

f_p is a sum of distances, which is not smooth where a distance is zero, so each step
minimises the usual majoriser of a distance, ||e|| <= ||e||^2 / (2 d) + d / 2 with d the
current distance, linearised through the Jacobian: a weighted least-squares (Gauss-Newton)
problem in all 4m joints at once, plus eta * f_d (a quadratic) and a Levenberg-Marquardt
damping term. A step is kept only if eq. (7) improves; joints held at a limit that the
step would push past are taken out of it (an active set).
"""
from __future__ import annotations

import numpy as np

from motion_cpu.planning import kinematics
from motion_cpu.planning.fitness import TrajectoryFitness

#: One analytic Jacobian of a whole trajectory costs about this many eq. (7) evaluations of it
#: (measured: ~2.5x the FK of the same configurations); the budget counts it so.
JACOBIAN_COST_EVALS = 3
#: Distances below this (m) are treated as this in the majoriser's weight 1 / d.
DISTANCE_FLOOR_M = 1e-9


def _difference_hessian(m: int, with_start: bool) -> np.ndarray:
    """L = D^T D (m, m) for f_d = ||D theta - b||^2, D the first differences (and theta_0 - start)."""
    d = np.diff(np.eye(m), axis=0)
    if with_start:
        d = np.vstack([np.eye(m)[:1], d])
    return d.T @ d


class GaussNewton:
    """Damped Gauss-Newton steps for k trajectories at once (one batch) on a :class:`TrajectoryFitness`."""

    def __init__(self, fitness: TrajectoryFitness, lo: np.ndarray, hi: np.ndarray, k: int):
        self.fitness, self.m = fitness, fitness.m
        m = self.m
        self.lo, self.hi = np.tile(lo, m), np.tile(hi, m)
        # eta f_d has the constant Hessian 2 eta (L kron I4) in the flattened joints.
        self.h_motion = 2.0 * fitness.eta * np.kron(_difference_hessian(m, fitness.start_rad is not None), np.eye(4))
        self.lam = np.full(k, 1e-4)
        self.rows = np.arange(m)
        self.eye = np.eye(4 * m)

    def gradient_motion(self, x: np.ndarray) -> np.ndarray:
        """Gradient of eta * f_d (k, m, 4)."""
        steps = np.diff(x, axis=-2)
        g = np.zeros_like(x)
        g[:, 1:] += steps
        g[:, :-1] -= steps
        if self.fitness.start_rad is not None:
            g[:, 0] += x[:, 0] - self.fitness.start_rad
        return 2.0 * self.fitness.eta * g

    def step(self, x: np.ndarray) -> np.ndarray:
        """A damped Gauss-Newton step from each of ``x`` (k, m, 4); returns the candidates, clipped to the limits."""
        k, m = x.shape[0], self.m
        pos, jac = kinematics.jacobian(self.fitness.arm, x)      # (k, m, 3), (k, m, 3, 4)
        err = pos - self.fitness.targets_m
        w = 1.0 / np.maximum(np.linalg.norm(err, axis=-1), DISTANCE_FLOOR_M)  # the majoriser's weights
        jt = np.swapaxes(jac, -1, -2)                            # (k, m, 4, 3)
        grad = (jt @ (err * w[..., None])[..., None])[..., 0] + self.gradient_motion(x)
        h = np.broadcast_to(self.h_motion, (k, 4 * m, 4 * m)).copy()
        h5 = h.reshape(k, m, 4, m, 4)
        h5[:, self.rows, :, self.rows, :] += np.moveaxis(w[..., None, None] * (jt @ jac), 0, 1)
        diag = np.einsum("kii->ki", h)
        diag += self.lam[:, None] * (1.0 + diag)                 # Levenberg-Marquardt damping
        g = grad.reshape(k, -1)
        xf = x.reshape(k, -1)
        # Active set: a joint at a limit that the descent direction pushes past stays there.
        held = ((xf <= self.lo + 1e-12) & (g > 0)) | ((xf >= self.hi - 1e-12) & (g < 0))
        if held.any():
            h[held[:, :, None] | held[:, None, :]] = 0.0
            h += held[:, :, None] * self.eye
            g = np.where(held, 0.0, g)
        delta = np.linalg.solve(h, -g[..., None])[..., 0]
        return np.clip(xf + delta, self.lo, self.hi).reshape(x.shape)

    def accepted(self, ok: np.ndarray) -> None:
        """Levenberg-Marquardt: relax the damping after a kept step, raise it after a refused one."""
        self.lam = np.where(ok, np.maximum(self.lam / 3.0, 1e-12), np.minimum(self.lam * 4.0, 1e6))


def restore(arm: str, x: np.ndarray, targets_m: np.ndarray, lo: np.ndarray, hi: np.ndarray,
            damping: float = 1e-9) -> np.ndarray:
    """One minimum-norm Gauss-Newton step per configuration towards its target, f_d ignored.

    Candidates (..., m, 4): each configuration moves by J^T (J J^T + damping I)^-1 (target - p),
    the smallest joint change that closes its linearised error (clipped to the limits).
    """
    pos, jac = kinematics.jacobian(arm, x)
    err = targets_m - pos
    jjt = jac @ np.swapaxes(jac, -1, -2) + damping * np.eye(3)
    y = np.linalg.solve(jjt, err[..., None])
    return np.clip(x + (np.swapaxes(jac, -1, -2) @ y)[..., 0], lo, hi)
