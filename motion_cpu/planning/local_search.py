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
#: The step's block-tridiagonal system is one dense solve up to DENSE_MAX_M configurations and is
#: solved in chunks of CHUNK_M configurations above. Per step, 4 starts, CPU on a loaded 2-core
#: machine: one dense solve of all 4m joints 0.25-0.4 ms at m = 10 and 0.5-0.8 ms at m = 20, but
#: 7-20 ms at m = 30 and 20-120 ms at m = 40 (multi-threaded BLAS spinning against other work);
#: in chunks of 6, 0.6 ms at m = 24 and 0.8 ms at m = 34 (chunks of 12: 1.0 and 1.8 ms).
DENSE_MAX_M = 12
CHUNK_M = 6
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
    the position term is one 4x4 block per configuration). Above ``DENSE_MAX_M`` configurations
    it is solved chunk by chunk (``CHUNK_M`` configurations each) rather than as one dense
    (4m x 4m) system: the same step, many times cheaper at the m a gesture gets (20-40), and
    without the multi-threaded BLAS calls whose threads spin against other work on a loaded
    2-core machine.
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
        # The matrix H (4m x 4m) is block tridiagonal; it is solved by the block Thomas algorithm
        # over chunks of CHUNK_M configurations (up to DENSE_MAX_M: one plain dense solve). Padding
        # configurations (identity rows, no coupling) fill the last chunk.
        c = m if m <= DENSE_MAX_M else CHUNK_M
        n = -(-m // c)
        mp = n * c
        h = np.zeros((k, mp, 4, mp, 4))
        rows = np.arange(mp)
        diag = np.broadcast_to(np.eye(4), (k, mp, 4, 4)).copy()
        diag[:, :m] = a
        h[:, rows, :, rows, :] = np.moveaxis(diag, 0, 1)
        off = np.arange(m - 1)
        h[:, off, idx[:, None], off + 1, idx[:, None]] = np.swapaxes(b, 1, 2)  # (k, 4, m-1)
        h[:, off + 1, idx[:, None], off, idx[:, None]] = np.swapaxes(b, 1, 2)
        rhs = np.zeros((k, mp * 4))
        rhs[:, :4 * m] = -g.reshape(k, -1)
        if n == 1:
            delta = np.linalg.solve(h.reshape(k, 4 * mp, 4 * mp), rhs[..., None])[..., 0]
        else:
            h6 = h.reshape(k, n, 4 * c, n, 4 * c)
            y = rhs.reshape(k, n, 4 * c, 1).copy()
            inv = np.empty((k, n, 4 * c, 4 * c))
            s_j = h6[:, 0, :, 0, :]
            for j in range(n):
                if j > 0:
                    lower = h6[:, j, :, j - 1, :]                       # = upper(j-1) transposed
                    t = lower @ inv[:, j - 1]
                    s_j = h6[:, j, :, j, :] - t @ h6[:, j - 1, :, j, :]
                    y[:, j] -= t @ y[:, j - 1]
                inv[:, j] = np.linalg.inv(s_j)
            out = np.empty_like(y)
            out[:, n - 1] = inv[:, n - 1] @ y[:, n - 1]
            for j in range(n - 2, -1, -1):
                out[:, j] = inv[:, j] @ (y[:, j] - h6[:, j, :, j + 1, :] @ out[:, j + 1])
            delta = out.reshape(k, -1)
        return np.clip(x + delta[:, :4 * m].reshape(x.shape), self.lo, self.hi)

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
