"""Diagnostic motions: named test trajectories that exercise the whole servo chain without sensing."""
from __future__ import annotations

import math
from typing import Callable

from common.joints import NEUTRAL_POSE_RAD

RAMP_S = 1.5


def _blend(start: dict[str, float], goal: dict[str, float], alpha: float) -> dict[str, float]:
    a = min(max(alpha, 0.0), 1.0)
    a = a * a * (3 - 2 * a)  # smoothstep: no velocity jump at either end
    return {k: start.get(k, NEUTRAL_POSE_RAD[k]) * (1 - a) + goal[k] * a for k in goal}


def neutral(t0_s: float) -> Callable[[float], dict[str, float]]:
    """Hold the neutral pose."""
    return lambda _now_s: dict(NEUTRAL_POSE_RAD)


def wave(t0_s: float, period_s: float = 2.0) -> Callable[[float], dict[str, float]]:
    """Raise the right arm and wave the forearm side to side; the head nods along."""
    def source(now_s: float) -> dict[str, float]:
        t = now_s - t0_s
        phase = 2 * math.pi * t / period_s
        goal = dict(NEUTRAL_POSE_RAD)
        goal.update({
            "r_shoulder_pitch": 1.2,
            "r_shoulder_roll": 0.6 + 0.35 * math.sin(phase),
            "r_upper_arm_yaw": 0.0,
            "r_elbow": 1.2 + 0.3 * math.sin(phase + 0.5),
            "head_pan": 0.25 * math.sin(phase / 2),
        })
        return _blend(NEUTRAL_POSE_RAD, goal, t / RAMP_S)
    return source


DIAGNOSTICS: dict[str, Callable[[float], Callable[[float], dict[str, float]]]] = {
    "none": neutral,
    "wave": wave,
}
