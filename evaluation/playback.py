"""A clip as the servos are commanded: joint samples streamed through the actuator path's limiters.

One ``JointLimiter`` per joint, one period per sample, starting at rest on the first sample,
as the servo driver does (``motion_cpu/actuation/servo_driver.py``). For tests and benchmarks.
"""
from __future__ import annotations

import numpy as np

from common.joints import ARM_JOINTS, BY_NAME
from motion_cpu.actuation.limiter import JointLimiter


def commanded(arm: str, wanted_rad: np.ndarray, period_s: float = 0.01) -> np.ndarray:
    """The commands (k, 4) the arm's joints get for wanted positions (k, 4), one sample per period."""
    names = ARM_JOINTS[arm]
    limiters = [JointLimiter([BY_NAME[n]], period_s) for n in names]
    for limiter, name, value in zip(limiters, names, wanted_rad[0]):
        limiter.reset({name: float(value)})
    out = []
    for row in wanted_rad:
        wanted = dict(zip(names, row.tolist()))
        out.append([limiter.step(wanted)[name] for limiter, name in zip(limiters, names)])
    return np.array(out)
