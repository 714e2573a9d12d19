"""The joint table: names, CAN node IDs and limits of every servo, in one place.

The URDF in ``sim/urdf/hubot.urdf`` must agree with it (``tests/test_joints_urdf.py``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np


@dataclass(frozen=True)
class Joint:
    """One servo: its URDF joint name, CAN node ID and limits."""

    name: str
    node_id: int
    lower_rad: float
    upper_rad: float
    max_velocity_rad_s: float
    group: str  # "head", "right_arm", "left_arm", "right_gripper", "left_gripper", "base"
    #: The trajectory generator keeps every command within these (rad/s^2, rad/s^3).
    max_acceleration_rad_s2: float = 8.0
    max_jerk_rad_s3: float = 60.0

    def clamp(self, position_rad: float) -> float:
        """Clamp a position to the joint's limits (NaN is the caller's to reject)."""
        return min(max(position_rad, self.lower_rad), self.upper_rad)


#: The arms' jerk limit (rad/s^3): an arm reaches its full acceleration in 27 ms. At the head's 60 a
#: person's wave or up-and-down at the person's own tempo would not fit the arm (docs/behaviour.md,
#: "Following a clip"); the acceleration limit is what keeps the arm gentle.
ARM_JERK_RAD_S3 = 300.0

JOINTS: tuple[Joint, ...] = (
    Joint("head_pan", 1, -1.20, 1.20, 2.0, "head"),
    Joint("head_tilt", 2, -0.50, 0.60, 2.0, "head"),
    Joint("r_shoulder_pitch", 3, -0.80, 3.00, 2.5, "right_arm", max_jerk_rad_s3=ARM_JERK_RAD_S3),
    Joint("r_shoulder_roll", 4, -0.30, 2.50, 2.5, "right_arm", max_jerk_rad_s3=ARM_JERK_RAD_S3),
    Joint("r_upper_arm_yaw", 5, -1.50, 1.50, 3.0, "right_arm", max_jerk_rad_s3=ARM_JERK_RAD_S3),
    Joint("r_elbow", 6, 0.00, 2.40, 3.0, "right_arm", max_jerk_rad_s3=ARM_JERK_RAD_S3),
    Joint("r_gripper", 7, 0.00, 0.80, 2.0, "right_gripper"),
    Joint("l_shoulder_pitch", 8, -0.80, 3.00, 2.5, "left_arm", max_jerk_rad_s3=ARM_JERK_RAD_S3),
    Joint("l_shoulder_roll", 9, -0.30, 2.50, 2.5, "left_arm", max_jerk_rad_s3=ARM_JERK_RAD_S3),
    Joint("l_upper_arm_yaw", 10, -1.50, 1.50, 3.0, "left_arm", max_jerk_rad_s3=ARM_JERK_RAD_S3),
    Joint("l_elbow", 11, 0.00, 2.40, 3.0, "left_arm", max_jerk_rad_s3=ARM_JERK_RAD_S3),
    Joint("l_gripper", 12, 0.00, 0.80, 2.0, "left_gripper"),
)

#: The two drive wheels of the base: velocity-commanded (rad/s of the wheel), no position limits.
#: ``lower_rad``/``upper_rad`` hold the wheel's velocity range here.
WHEELS: tuple[Joint, ...] = (
    Joint("r_wheel", 13, -6.0, 6.0, 6.0, "base", max_acceleration_rad_s2=6.0, max_jerk_rad_s3=40.0),
    Joint("l_wheel", 14, -6.0, 6.0, 6.0, "base", max_acceleration_rad_s2=6.0, max_jerk_rad_s3=40.0),
)

BY_NAME: dict[str, Joint] = {j.name: j for j in JOINTS}
BY_NODE: dict[int, Joint] = {j.node_id: j for j in JOINTS}
#: Every servo the controller commands: the position joints, then the wheels; and by name.
ALL_SERVOS: tuple[Joint, ...] = (*JOINTS, *WHEELS)
BY_ANY_NAME: dict[str, Joint] = {j.name: j for j in ALL_SERVOS}

#: The 4 arm joints of each arm, in chain order (shoulder to elbow).
ARM_JOINTS: dict[str, tuple[str, ...]] = {
    "right": ("r_shoulder_pitch", "r_shoulder_roll", "r_upper_arm_yaw", "r_elbow"),
    "left": ("l_shoulder_pitch", "l_shoulder_roll", "l_upper_arm_yaw", "l_elbow"),
}

#: End-effector link of each arm in the URDF (the palm centre).
END_EFFECTOR_LINK: dict[str, str] = {"right": "r_hand", "left": "l_hand"}

#: The pose the servos go to on start and that a fresh SOM node starts from.
NEUTRAL_POSE_RAD: dict[str, float] = {j.name: 0.0 for j in JOINTS} | {
    "r_elbow": 0.3,
    "l_elbow": 0.3,
}


def arm_limits(arm: str) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits (rad) of an arm's 4 joints, as arrays of shape (4,)."""
    names = ARM_JOINTS[arm]
    lower = np.array([BY_NAME[n].lower_rad for n in names])
    upper = np.array([BY_NAME[n].upper_rad for n in names])
    return lower, upper


def names(joints: Iterable[Joint] = JOINTS) -> list[str]:
    """The names of the given joints, in table order."""
    return [j.name for j in joints]
