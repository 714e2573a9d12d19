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
from scipy.linalg.lapack import dpbsv as _pbsv

from motion_cpu.planning import kinematics
from motion_cpu.planning.fitness import TrajectoryFitness

#: One analytic Jacobian of a whole trajectory costs about this many eq. (7) evaluations of it
#: (measured: ~2.5x the FK of the same configurations); the budget counts it so.
JACOBIAN_COST_EVALS = 3
#: Half-bandwidth of the step's matrix with the joints of configuration p at rows 4p..4p+3: a joint
#: is coupled with the other joints of its configuration (<= 3 rows away) and with itself in the
#: neighbouring configurations (4 rows away).
BANDWIDTH = 4
#: Distances below this (m) are treated as this in the majoriser's weight 1 / d.
DISTANCE_FLOOR_M = 1e-9


def _difference_hessian(m: int, with_start: bool) -> np.ndarray:
    """L = D^T D (m, m) for f_d = ||D theta - b||^2, D the first differences (and theta_0 - start)."""
    d = np.diff(np.eye(m), axis=0)
    if with_start:
        d = np.vstack([np.eye(m)[:1], d])
    return d.T @ d


class GaussNewton:
    """Damped Gauss-Newton steps for k trajectories at once (one batch) on a :class:`TrajectoryFitness`.

    The step's matrix is block tridiagonal (f_d couples a configuration only with its neighbours;
    the position term is one 4x4 block per configuration), so it is solved as a band of
    half-width ``BANDWIDTH`` by a banded Cholesky factorisation: O(m) per start, single-threaded,
    where a dense (4m x 4m) solve is O(m^3) and its multi-threaded BLAS calls spin against
    other work on a loaded 2-core machine.
    """

    def __init__(self, fitness: TrajectoryFitness, lo: np.ndarray, hi: np.ndarray, k: int):
        self.fitness, self.m = fitness, fitness.m
        m = self.m
        self.lo, self.hi = np.tile(lo, m).reshape(m, 4), np.tile(hi, m).reshape(m, 4)
        # eta f_d has the constant Hessian 2 eta (L kron I4): L's diagonal on each block, -2 eta I4 between neighbours.
        self.motion_diag = 2.0 * fitness.eta * np.diag(_difference_hessian(m, fitness.start_rad is not None))
        self.motion_off = -2.0 * fitness.eta
        self.lam = np.full(k, 1e-4)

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
        g = (jt @ (err * w[..., None])[..., None])[..., 0] + self.gradient_motion(x)   # (k, m, 4)
        a = w[..., None, None] * (jt @ jac)                      # diagonal blocks (k, m, 4, 4)
        idx = np.arange(4)
        a[..., idx, idx] += self.motion_diag[None, :, None]
        a[..., idx, idx] *= 1.0 + self.lam[:, None, None]        # Levenberg-Marquardt damping:
        a[..., idx, idx] += self.lam[:, None, None]              # diag += lam (1 + diag)
        # Active set: a joint at a limit that the descent direction pushes past stays there.
        held = ((x <= self.lo + 1e-12) & (g > 0)) | ((x >= self.hi - 1e-12) & (g < 0))   # (k, m, 4)
        b = np.full((k, max(m - 1, 0), 4), self.motion_off)     # the diagonal of the block between i and i+1
        if held.any():
            a[held[..., :, None] | held[..., None, :]] = 0.0
            a[..., idx, idx] += held
            g = np.where(held, 0.0, g)
            b[held[:, :-1] | held[:, 1:]] = 0.0
        # The matrix H (4m x 4m) is symmetric positive definite and banded: within a configuration's
        # 4x4 block the joints are at most 3 apart, and f_d couples a joint only with itself in the
        # neighbouring configurations, 4 apart. So one banded Cholesky solve (LAPACK dpbsv) per start.
        delta = np.empty((k, 4 * m))
        band = np.zeros((k, BANDWIDTH + 1, m, 4))               # LAPACK's upper band storage
        band[:, BANDWIDTH] = a[..., idx, idx]
        for d in range(1, 4):                                   # within a block: H[4p+r, 4p+r+d]
            band[:, BANDWIDTH - d, :, d:] = a[..., idx[:4 - d], idx[d:]]
        band[:, 0, 1:] = b                                      # between blocks: H[4p+j, 4(p+1)+j]
        band = band.reshape(k, BANDWIDTH + 1, 4 * m)
        rhs = -g.reshape(k, -1)
        for i in range(k):
            _, delta[i], info = _pbsv(band[i], rhs[i])
            if info != 0:  # not positive definite (cannot happen with the damping): no step from this start
                delta[i] = 0.0
        return np.clip(x + delta.reshape(x.shape), self.lo, self.hi)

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
