"""Time a learned motion against the joints' limits, as close to the person's tempo as the arm allows.

A plan is m configurations, each to be reached when the person passed its point (``times_s``).
The joint path through them is a cubic spline in the person's time s (at rest at both ends), so
at s' = ds/dt = 1 the arm moves exactly as the person did. Where that asks more of a joint than
its share of the speed or acceleration limit (or at the ends, where the arm starts and stops at rest), the arm must go slower, and may then go faster
than the person for a while to catch up:

1. TOPP-RA (``toppra``, time-optimal path parametrisation by reachability analysis) gives the
   controllable sets: at each grid point of s, the path velocities from which the rest of the
   path can still be followed within the limits and stopped at the end; s' is also capped at
   ``CATCH_UP`` (the arm never runs more than that much faster than the person).
2. A forward pass picks, at each grid point, the path velocity within those sets and within
   the accelerations reachable from the last one that is nearest to the one that brings the
   arm back onto the person's clock (s' = 1 + lateness / ``CATCH_UP_S``). TOPP-RA's own pass picks
   the largest (time-optimal); this one tracks the person.
3. The timed path is sampled into a dense clip (``clip.Clip``), smoothed ``SMOOTHING_S`` wide for
   the jerk limit, and checked against every limit (speed, acceleration, jerk) at the clip's
   share; a clip that still asks too much is slowed as a whole (``Clip.slowdown_for_limits``).

``lateness`` is the largest gap between the arm's clock and the person's along the path, as a
share of the gesture's duration: the timing the arm gave up. ``too_fast`` is how much slower
than demonstrated the motion would have to play as a whole to fit (1.0: it fits as shown).
"""
from __future__ import annotations

import logging
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import toppra
import toppra.algorithm as algo
import toppra.constraint as constraint
from scipy.interpolate import CubicSpline

from common.joints import ARM_JOINTS, BY_NAME
from motion_cpu.planning.clip import LIMIT_SHARE, Clip

log = logging.getLogger(__name__)

#: The arm may run this much faster than the person for a while, to catch up after a slow stretch.
CATCH_UP = 1.6
#: Lateness is made up over about this long (s).
CATCH_UP_S = 0.25
#: Grid step of the parametrisation in the person's time (s), and the most grid points.
GRID_S = 0.01
MAX_GRID = 800
#: Width of the smoothing of the timed clip (s): enough to bring its jerk within the limit.
SMOOTHING_S = 0.1
#: Step of the dense clip handed to the player (s).
SAMPLE_S = 0.02
#: The parametrisation keeps to these shares of the limits the clip is checked against, the next
#: one when the clip fails the check: sampling and smoothing the timed path move its peaks by a few
#: per cent (more where the arm sets off from rest).
PARAMETRISE_SHARES = (0.92, 0.84, 0.72)
#: Timings kept, by motion: a learned motion is timed once (at its trial, or when it is first
#: recognised) and every answer with it reuses that (the parametrisation takes 10-30 ms).
CACHED_TIMINGS = 64


@dataclass(frozen=True)
class Timing:
    """How a motion is played: the clip, and what the arm gave up in time to stay within its limits."""

    clip: Clip
    #: Largest |arm's time - person's time| at the same point of the path, as a share of the duration.
    lateness: float
    #: The played motion's span against the demonstrated one (>= 1 when the arm ends late).
    duration_ratio: float
    #: Uniform slowdown the demonstrated timing would need to fit the limits (1.0: it fits as shown).
    too_fast: float
    #: "toppra" (timed along the spline), "uniform" (slowed as a whole: the check after it failed).
    method: str = "toppra"


def joint_limits(arm: str, share: float) -> tuple[np.ndarray, np.ndarray]:
    """The arm's joint speed and acceleration limits (4,) each, times ``share``."""
    joints = [BY_NAME[n] for n in ARM_JOINTS[arm]]
    return (np.array([j.max_velocity_rad_s for j in joints]) * share,
            np.array([j.max_acceleration_rad_s2 for j in joints]) * share)


def _spline(trajectory_rad: np.ndarray, times_s: np.ndarray) -> CubicSpline:
    return CubicSpline(times_s, trajectory_rad, axis=0, bc_type="clamped")


def too_fast(arm: str, trajectory_rad: np.ndarray, times_s: np.ndarray, share: float = LIMIT_SHARE) -> float:
    """The uniform slowdown the motion, splined through its configurations at the person's times, needs (>= 1)."""
    times_s = np.asarray(times_s, dtype=float)
    spline = _spline(np.asarray(trajectory_rad, dtype=float), times_s)
    s = np.linspace(times_s[0], times_s[-1], max(50, int((times_s[-1] - times_s[0]) / GRID_S)))
    v_lim, a_lim = joint_limits(arm, share)
    v = np.max(np.abs(spline(s, 1)) / v_lim)
    a = np.max(np.abs(spline(s, 2)) / a_lim)
    return float(max(1.0, v, np.sqrt(a)))


def _parametrise(arm: str, spline: CubicSpline, grid: np.ndarray, share: float) -> np.ndarray | None:
    """Path velocities s' (N+1,) at the grid points that track the person's clock, or None if TOPP-RA fails."""
    v_lim, a_lim = joint_limits(arm, share)

    class _Path(toppra.interpolator.AbstractGeometricPath):
        def __call__(self, ss, order=0):
            return spline(ss, order)

        @property
        def dof(self):
            return 4

        @property
        def path_interval(self):
            return np.array([grid[0], grid[-1]])

    class _CappedVelocity(constraint.JointVelocityConstraint):
        """Joint speeds, and s' <= CATCH_UP (x = s'^2 <= CATCH_UP^2)."""

        def compute_constraint_params(self, path, gridpoints):
            params = super().compute_constraint_params(path, gridpoints)
            params[-1][:, 1] = np.minimum(params[-1][:, 1], CATCH_UP ** 2)
            return params

    path = _Path()
    accel = constraint.JointAccelerationConstraint(a_lim, discretization_scheme=constraint.DiscretizationType.Interpolation)
    inst = algo.TOPPRA([_CappedVelocity(v_lim), accel], path, gridpoints=grid, solver_wrapper="seidel")
    logging.getLogger("toppra").setLevel(logging.ERROR)  # a failure is reported here, not as its warnings
    K = inst.compute_controllable_sets(0.0, 0.0)
    if K is None or np.isnan(K).any() or K[0, 0] > 1e-9:
        return None
    # Forward pass: x = s'^2, u = s'' constant on each interval, x[i+1] = x[i] + 2 ds u.
    qd, qdd = spline(grid, 1), spline(grid, 2)
    ds = np.diff(grid)
    x = np.zeros(len(grid))
    t = 0.0
    for i in range(len(grid) - 1):
        # Accelerations allowed on the interval, at both its ends (TOPP-RA's "interpolation" scheme):
        # -a <= q'(s_i) u + q''(s_i) x_i <= a and -a <= q'(s_i+1) u + q''(s_i+1) (x_i + 2 ds u) <= a.
        lo, hi = -np.inf, np.inf
        for j in range(4):
            for a, b in ((qd[i, j], qdd[i, j] * x[i]),
                         (qd[i + 1, j] + 2.0 * ds[i] * qdd[i + 1, j], qdd[i + 1, j] * x[i])):
                if abs(a) < 1e-12:
                    continue
                u1, u2 = (-a_lim[j] - b) / a, (a_lim[j] - b) / a
                lo, hi = max(lo, min(u1, u2)), min(hi, max(u1, u2))
        reach_lo = x[i] + 2.0 * ds[i] * lo if np.isfinite(lo) else -np.inf
        reach_hi = x[i] + 2.0 * ds[i] * hi if np.isfinite(hi) else np.inf
        low, high = max(K[i + 1, 0], reach_lo, 0.0), min(K[i + 1, 1], reach_hi)
        if high < low:  # rounding at the edge of a set: the nearest controllable value
            high = low = float(np.clip(high, K[i + 1, 0], K[i + 1, 1]))
        late = t - (grid[i] - grid[0])
        want = float(np.clip(1.0 + late / CATCH_UP_S, 0.0, CATCH_UP)) ** 2
        x[i + 1] = float(np.clip(want, low, high))
        sd0, sd1 = np.sqrt(x[i]), np.sqrt(x[i + 1])
        t += 2.0 * ds[i] / max(sd0 + sd1, 1e-9)
    return np.sqrt(np.maximum(x, 0.0))


_cache: OrderedDict[tuple, Timing] = OrderedDict()
_cache_lock = threading.Lock()


def time_motion(arm: str, trajectory_rad: np.ndarray, times_s: np.ndarray, share: float = LIMIT_SHARE) -> Timing:
    """The clip that plays configurations (m, 4) reached at ``times_s`` (m,) as near the person's tempo as the limits allow."""
    traj = np.ascontiguousarray(trajectory_rad, dtype=float)
    times = np.asarray(times_s, dtype=float)
    times = np.ascontiguousarray(times - times[0])
    key = (arm, float(share), traj.shape, traj.tobytes(), times.tobytes())
    with _cache_lock:
        if key in _cache:
            _cache.move_to_end(key)
            return _cache[key]
    timing = _time_motion(arm, traj, times, share)
    with _cache_lock:
        _cache[key] = timing
        while len(_cache) > CACHED_TIMINGS:
            _cache.popitem(last=False)
    return timing


def _time_motion(arm: str, traj: np.ndarray, times: np.ndarray, share: float) -> Timing:
    duration = float(times[-1])
    fast = too_fast(arm, traj, times, share)
    spline = _spline(traj, times)
    n = int(min(MAX_GRID, max(20, np.ceil(duration / GRID_S))))
    grid = np.linspace(0.0, duration, n + 1)
    for margin in PARAMETRISE_SHARES:
        try:
            sd = _parametrise(arm, spline, grid, margin * share)
        except (ValueError, ArithmeticError, RuntimeError) as err:  # a path TOPP-RA cannot handle: slow it as a whole
            log.warning("time-optimal parametrisation failed (%s); the motion is slowed as a whole", err)
            break
        if sd is None:
            break
        # Time at each grid point: ds / mean s' over each interval (s' = 0 only at the ends).
        dt = 2.0 * np.diff(grid) / np.maximum(sd[1:] + sd[:-1], 1e-9)
        t = np.concatenate([[0.0], np.cumsum(dt)])
        if not (np.all(np.isfinite(t)) and np.all(dt > 0)):
            break
        samples = np.unique(np.concatenate([np.arange(0.0, t[-1], SAMPLE_S), [t[-1]]]))
        s = np.interp(samples, t, grid)
        clip = Clip(arm, spline(s), samples, smoothing_s=SMOOTHING_S, timed=True)
        if max(clip.limit_ratios(share)) <= 1.0:
            lateness = float(np.max(np.abs(t - grid)) / max(duration, 1e-9))
            return Timing(clip, lateness, float(t[-1] / max(duration, 1e-9)), fast)
        # Sampling and smoothing moved a peak past the check: parametrise again further inside the limits.
    # The check failed (or TOPP-RA did): the demonstrated timing, slowed as a whole until it fits.
    clip = Clip(arm, traj, times, timed=True)
    factor = clip.slowdown_for_limits(share)
    return Timing(clip.slowed(factor), float(factor - 1.0), float(factor), fast, method="uniform")


def time_clip(clip: Clip, share: float = LIMIT_SHARE) -> Timing:
    """:func:`time_motion` of a clip's configurations and times (what the player plays)."""
    return time_motion(clip.arm, clip.trajectory_rad, clip.times_s, share)
