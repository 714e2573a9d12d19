"""How far a joint can have moved between two of its reports: the rule both servo protocols judge frames by.

A reported position is plausible within the joint's range +- RANGE_MARGIN_RAD and up to a step of
JUMP_SLACK x max speed x (interval + JUMP_JITTER_S) + JUMP_TOLERANCE_RAD from the last one taken;
RESYNC_FRAMES implausible reports in a row that follow each other are the servo's word (it really
is somewhere else). Used by the Hubot driver (``motion_cpu/actuation/bus_watch.py``) and the CiA 402
master (``common/can/cia402/master.py``).
"""
from __future__ import annotations

from common.joints import Joint

JUMP_SLACK = 1.5
JUMP_JITTER_S = 0.02
JUMP_TOLERANCE_RAD = 0.02
#: A servo never reports a position this far outside its limits (rad).
RANGE_MARGIN_RAD = 0.1
RESYNC_FRAMES = 5


def step_limit_rad(max_velocity_rad_s: float, dt_s: float) -> float:
    """The largest plausible change of position in ``dt_s`` for a joint of this top speed."""
    return JUMP_SLACK * max_velocity_rad_s * (max(0.0, dt_s) + JUMP_JITTER_S) + JUMP_TOLERANCE_RAD


def in_range(joint: Joint, position_rad: float) -> bool:
    """A position this joint's servo can report (its limits, with the margin)."""
    return joint.lower_rad - RANGE_MARGIN_RAD <= position_rad <= joint.upper_rad + RANGE_MARGIN_RAD
