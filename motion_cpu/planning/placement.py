"""Where in the reach the arm keeps the person's tempo best: the gesture moved within its plane.

The mapping (``targets.plane_map``) centres a gesture where it lies deepest in the arm's
reachable region. How fast the arm can draw it there depends on the levers: the sim's wave,
21 cm across at 2.5 s, asks a shoulder joint for 1.9x its acceleration limit in front of the
shoulder, and is played a third as late 18 cm higher. :func:`candidates` tries every translation of the targets on a
grid over the region that keeps them ``margin_m`` inside, moves a plan's configurations onto
each (minimum-norm IK steps, ``local_search.restore``) and estimates the time the arm loses to
its limits there (:func:`time_lost`); ``fit.plan_within_limits`` plans the best few and keeps
the one the player times closest to the person's tempo, if it beats the mapped place.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from common.joints import arm_limits
from motion_cpu.planning import kinematics, reach
from motion_cpu.planning.clip import LIMIT_SHARE
from motion_cpu.planning.local_search import restore
from motion_cpu.planning.timing import PARAMETRISE_SHARES, joint_limits

#: Grid step of the translations tried (m), and IK steps that move a plan onto each.
STEP_M = 0.05
RESTORE_STEPS = 10
#: A moved plan counts only if every configuration is this close to its target (m).
ON_TARGET_M = 3e-3
#: Instants along the gesture at which the joints' speed and acceleration are checked.
SAMPLES = 120
#: The share of the limits the player's timing keeps to.
SHARE = PARAMETRISE_SHARES[0] * LIMIT_SHARE
#: Places estimated to lose less time than the plan's own by this share of the gesture's duration are tried,
#: at most CANDIDATES of them (each is planned: the estimate moves a plan by IK alone, without eq. 7's f_d).
MIN_GAIN = 0.02
CANDIDATES = 2


def time_lost(arm: str, trajectories_rad: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """Estimated time each trajectory (k, m, 4) loses to the joint limits, as a share of its duration (k,).

    At each instant the arm must slow by r = max(speed / limit, sqrt(acceleration / limit)) (at
    ``SHARE`` of the limits) where r > 1: the loss is the mean of r - 1 over the gesture, along a
    cubic spline through the configurations at the person's times.
    """
    v_lim, a_lim = joint_limits(arm, SHARE)
    spline = CubicSpline(times_s, np.moveaxis(trajectories_rad, 1, 0), axis=0, bc_type="not-a-knot")
    s = np.linspace(times_s[0], times_s[-1], SAMPLES)
    r = np.maximum(np.max(np.abs(spline(s, 1)) / v_lim, axis=-1), np.sqrt(np.max(np.abs(spline(s, 2)) / a_lim, axis=-1)))
    return np.mean(np.maximum(r - 1.0, 0.0), axis=0)


def candidates(arm: str, trajectory_rad: np.ndarray, targets_m: np.ndarray, times_s: np.ndarray,
               plane_x_m: float, margin_m: float, count: int = CANDIDATES) -> list[tuple[np.ndarray, np.ndarray]]:
    """The ``count`` translations of ``targets_m`` (m, 3) within reach where the arm would lose least time, best
    first, each as (moved targets, the plan ``trajectory_rad`` (m, 4) moved onto them as a start); only those
    estimated to lose at least ``MIN_GAIN`` less than the plan where it is (none: keep it there)."""
    targets = np.asarray(targets_m, dtype=float)
    times = np.asarray(times_s, dtype=float)
    region = reach.region(arm, plane_x_m)
    lo, hi = arm_limits(arm)
    box = (targets.max(axis=0) + targets.min(axis=0)) / 2.0
    ys = np.arange(region.ys[0], region.ys[-1] + 1e-9, STEP_M) - box[1]
    zs = np.arange(region.zs[0], region.zs[-1] + 1e-9, STEP_M) - box[2]
    offsets = np.array([[0.0, dy, dz] for dy in ys for dz in zs
                        if region.inside(targets[:, 1] + dy, targets[:, 2] + dz, margin_m).all()]).reshape(-1, 3)
    if not len(offsets):
        return []
    goals = targets[None] + offsets[:, None, :]
    q = np.repeat(np.asarray(trajectory_rad, dtype=float)[None], len(offsets), axis=0)
    for _ in range(RESTORE_STEPS):
        q = restore(arm, q, goals, lo, hi, damping=1e-6)
    lost = time_lost(arm, q, times)
    lost[np.linalg.norm(kinematics.forward(arm, q) - goals, axis=-1).max(axis=1) > ON_TARGET_M] = np.inf
    here = time_lost(arm, np.asarray(trajectory_rad, dtype=float)[None], times)[0]
    best = [int(k) for k in np.argsort(lost)[:count] if lost[k] <= here - MIN_GAIN]
    return [(goals[k], q[k]) for k in best]


def where_drawn(arm: str, trajectory_rad: np.ndarray, targets_m: np.ndarray, plane_x_m: float,
                margin_m: float) -> np.ndarray:
    """``targets_m`` (m, 3) moved in their plane to where ``trajectory_rad`` (a node's best, m x 4) drew its hand
    path (box centre on box centre), if they lie within reach there; else as they are."""
    targets = np.asarray(targets_m, dtype=float)
    drawn = kinematics.forward(arm, np.asarray(trajectory_rad, dtype=float))
    shift = (drawn.max(axis=0) + drawn.min(axis=0) - targets.max(axis=0) - targets.min(axis=0)) / 2.0
    shift[0] = 0.0
    moved = targets + shift
    return moved if reach.region(arm, plane_x_m).inside(moved[:, 1], moved[:, 2], margin_m).all() else targets


def placer(arm: str, plane_x_m: float, margin_m: float):
    """A ``fit.Placer`` for ``arm``: the :func:`candidates` for a plan's targets at the plan's own times."""
    def place(targets_m: np.ndarray, plan) -> list[tuple[np.ndarray, np.ndarray]]:
        return candidates(arm, plan.trajectory_rad, targets_m, plan.times_s, plane_x_m, margin_m)
    return place
