"""Plan a gesture the arm can play at the person's tempo: smaller where it is too fast at full size.

The player times every motion along its joint path against the joints' speed and acceleration
limits (``timing.py``: TOPP-RA, tracking the person's clock, and the clip's jerk check), so a
motion that asks too much is played late where it must, never beyond a limit. A person's wave or
up-and-down at the size the mapping gives it (``targets.plane_map``) can be so fast that it would
end far behind the person: speed and acceleration grow with the size of a motion at a given
tempo, so the target path is shrunk about its centre and planned again, from the last plan
(eq. 6's warm start), until the arm keeps within ``ssga2.timing_tolerance`` of the person's clock,
down to ``ssga2.min_scale``. Size gives way first, then time (``ssga2.fit_to_limits = "slow"``
keeps the size and gives way in time only). :class:`Fit` says what was given up, and by how much.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np

from motion_cpu.planning import kinematics, placement, reach
from motion_cpu.planning.clip import Clip
from motion_cpu.planning.ssga2 import PlanResult
from motion_cpu.planning.timing import time_motion

#: Re-plans at most after the first plan.
FIT_ROUNDS = 3
#: The size estimate aims this far inside the tolerance, so the re-plan lands within it.
FIT_MARGIN = 0.8
#: Default lateness allowed before size gives way (``ssga2.timing_tolerance``).
TIMING_TOLERANCE = 0.07

Planner = Callable[[np.ndarray, np.ndarray | None], PlanResult]
#: Places within reach where the arm may keep the tempo better, given targets (m, 3) and a plan of them:
#: [(moved targets, a start for the plan there), ...], best first (``placement.candidates``).
Placer = Callable[[np.ndarray, PlanResult], "list[tuple[np.ndarray, np.ndarray]]"]


@dataclass(frozen=True)
class Fit:
    """What a plan gave up to fit the arm: size (``scale`` < 1), time (``lateness`` > 0), or nothing."""

    scale: float            # planned size / mapped size
    too_fast: float         # at the mapped size, how much slower the person's timing would have to play as a whole
    lateness: float         # as played: the largest gap between the arm's and the person's clock / duration
    duration_ratio: float   # as played: the motion's span / the demonstrated one
    tolerance: float
    #: How far (m) the gesture was moved within reach from where it was mapped, to keep the tempo.
    moved_m: float = 0.0

    @property
    def gave_up(self) -> str:
        """"nothing", "size", "time" or "size and time"."""
        size, time = self.scale < 0.999, self.lateness > self.tolerance
        return {(False, False): "nothing", (True, False): "size", (False, True): "time"}.get((size, time), "size and time")

    def as_event(self) -> dict[str, Any]:
        """The fields a trial's event carries."""
        return {"scale": round(self.scale, 3), "too_fast": round(self.too_fast, 3), "lateness": round(self.lateness, 3),
                "duration_ratio": round(self.duration_ratio, 3), "gave_up": self.gave_up,
                "moved_cm": round(self.moved_m * 100.0, 1)}


def limit_ratio(plan: PlanResult, arm: str) -> float:
    """The most the plan's clip (linear between configurations, smoothed) asks of any joint limit against its share."""
    if plan.times_s is None:
        return 1.0
    return max(Clip(arm, plan.trajectory_rad, plan.times_s).limit_ratios())


def report(plan: PlanResult, arm: str, scale: float = 1.0, tolerance: float = TIMING_TOLERANCE,
           too_fast: float | None = None) -> Fit | None:
    """How the player will time ``plan`` (None for an untimed plan)."""
    if plan.times_s is None:
        return None
    timing = time_motion(arm, plan.trajectory_rad, plan.times_s)
    return Fit(scale=float(scale), too_fast=float(timing.too_fast if too_fast is None else too_fast),
               lateness=timing.lateness, duration_ratio=timing.duration_ratio, tolerance=tolerance)


def fit_fields(plan: PlanResult, arm: str, scale: float = 1.0) -> dict[str, Any]:
    """A trial event's fields on the fit: scale, too_fast, lateness, duration_ratio, gave_up, and the
    hand's planned extent ``size_cm`` (the larger side of its box in the target plane)."""
    fit = plan.fit if isinstance(plan.fit, Fit) else report(plan, arm, scale)
    out = {"size_cm": round(reach.plane_extent_m(kinematics.forward(arm, plan.trajectory_rad)) * 100.0, 1)}
    return out | (fit.as_event() if fit is not None else {"scale": round(scale, 3), "gave_up": "untimed"})


def _size_for(plan: PlanResult, arm: str, goal: float, smallest: float) -> float:
    """The share of the plan's size (in joint space, about its mean pose) at which it keeps within ``goal`` lateness."""
    q, times = plan.trajectory_rad, plan.times_s
    mean = q.mean(axis=0)
    low, high = smallest, 1.0
    if time_motion(arm, mean + low * (q - mean), times).lateness > goal:
        return low
    for _ in range(6):
        mid = (low + high) / 2.0
        if time_motion(arm, mean + mid * (q - mean), times).lateness <= goal:
            low = mid
        else:
            high = mid
    return low


def size_floor(targets: np.ndarray, min_scale: float, min_size_m: float) -> float:
    """The smallest scale shrinking may take ``targets`` (m, 3) to: ``min_scale``, and never below
    ``min_size_m`` across (the larger side of its box in the plane) unless it was mapped smaller."""
    return float(min(1.0, max(min_scale, min_size_m / max(reach.plane_extent_m(targets), 1e-9))))


def plan_within_limits(targets: np.ndarray, arm: str, plan: Planner, min_scale: float, *,
                       tolerance: float = TIMING_TOLERANCE, keep_size: bool = False,
                       place: Placer | None = None) -> tuple[PlanResult, float]:
    """``plan(targets, initial)`` at full size, then smaller until the arm keeps the person's tempo, down to
    ``min_scale``; still too late there, moved by ``place`` where the arm keeps the tempo better: (plan, scale).

    The returned plan carries its :class:`Fit` (``PlanResult.fit``).
    """
    result = plan(targets, None)
    if result.times_s is None:
        return result, 1.0
    scale = 1.0
    fit = report(result, arm, scale, tolerance)
    centre = targets.mean(axis=0)
    too_fast = fit.too_fast
    for _ in range(0 if keep_size else FIT_ROUNDS):
        if fit.lateness <= tolerance or scale <= min_scale + 1e-9:
            break
        share = _size_for(result, arm, FIT_MARGIN * tolerance, min_scale / scale)
        mean = result.trajectory_rad.mean(axis=0)
        warm = mean + share * (result.trajectory_rad - mean)
        scale = max(min_scale, scale * share)
        result = plan(centre + scale * (targets - centre), warm)
        fit = report(result, arm, scale, tolerance, too_fast)
    # Still too fast at the size it got (its smallest, or kept): where in reach is it least late at that size?
    moved_m = 0.0
    if place is not None and fit.lateness > tolerance:
        here = centre + scale * (targets - centre)
        tried = [plan(goal, warm) for goal, warm in place(here, result)]
        if tried:  # the plan the estimate likes best, if the player's timing agrees
            there = min(tried, key=lambda p: placement.time_lost(arm, p.trajectory_rad[None], p.times_s)[0])
            there_fit = report(there, arm, scale, tolerance, too_fast)
            if there_fit.lateness < fit.lateness:
                moved_m = float(np.linalg.norm(kinematics.forward(arm, there.trajectory_rad).mean(axis=0)
                                               - kinematics.forward(arm, result.trajectory_rad).mean(axis=0)))
                result, fit = there, there_fit
    return replace(result, fit=replace(fit, moved_m=moved_m)), scale
