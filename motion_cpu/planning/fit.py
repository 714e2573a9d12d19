"""Plan a gesture the arm can play at the person's tempo: smaller where it is too fast at full size.

A person's wave or up-and-down can ask more of a joint than its speed, acceleration or jerk
limit allows (the clip's share of them, ``motion_cpu/actuation/clip.py``). Speed,
acceleration and jerk all grow with the size of the motion at a given tempo, so the target
path is shrunk about its centre by the ratio it exceeds the limits by and planned again, from
the last plan (eq. 6's warm start). The shape and the timing are the person's; only the size
gives way, down to ``ssga2.min_scale`` (``ssga2.fit_to_limits = "slow"`` keeps the size and
leaves the player to slow the clip down instead).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from motion_cpu.actuation.clip import Clip
from motion_cpu.planning.ssga2 import PlanResult

#: Re-plans at most; each one shrinks by the ratio still exceeded (with a margin).
FIT_ROUNDS = 3
FIT_MARGIN = 0.97

Planner = Callable[[np.ndarray, np.ndarray | None], PlanResult]


def limit_ratio(plan: PlanResult, arm: str) -> float:
    """The most the plan's clip asks of any joint limit (speed, acceleration, jerk) against its share: <= 1 fits."""
    if plan.times_s is None:
        return 1.0
    return max(Clip(arm, plan.trajectory_rad, plan.times_s).limit_ratios())


def plan_within_limits(targets: np.ndarray, arm: str, plan: Planner, min_scale: float) -> tuple[PlanResult, float]:
    """``plan(targets, initial)`` at full size, then smaller until its clip fits the limits: (plan, scale)."""
    result = plan(targets, None)
    centre = targets.mean(axis=0)
    scale = 1.0
    for _ in range(FIT_ROUNDS):
        ratio = limit_ratio(result, arm)
        if ratio <= 1.0 or scale <= min_scale:
            break
        scale = max(min_scale, scale * FIT_MARGIN / ratio)
        result = plan(centre + scale * (targets - centre), result.trajectory_rad)
    return result, scale
