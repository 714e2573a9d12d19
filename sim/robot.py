"""The PyBullet Hubot: load the URDF, map joints, command them, read them back."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p

from common.joints import END_EFFECTOR_LINK, JOINTS, NEUTRAL_POSE_RAD

URDF_PATH = Path(__file__).with_name("urdf") / "hubot.urdf"


class SimRobot:
    """One Hubot in a PyBullet client: the servo joints in joint-table order."""

    def __init__(self, client: int, base_position: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.client = client
        self.body = p.loadURDF(str(URDF_PATH), basePosition=base_position, useFixedBase=True,
                               physicsClientId=client)
        by_name, links = {}, {}
        for i in range(p.getNumJoints(self.body, physicsClientId=client)):
            info = p.getJointInfo(self.body, i, physicsClientId=client)
            by_name[info[1].decode()] = i
            links[info[12].decode()] = i
        self.joint_index = np.array([by_name[j.name] for j in JOINTS])
        self.link_index = links
        self.max_velocity = np.array([j.max_velocity_rad_s for j in JOINTS])
        for j, idx in zip(JOINTS, self.joint_index):
            p.resetJointState(self.body, int(idx), NEUTRAL_POSE_RAD[j.name], physicsClientId=client)
        # Wheels are parked: the base is not on the servo bus yet (docs/architecture.md).
        for wheel in ("r_wheel_joint", "l_wheel_joint"):
            p.setJointMotorControl2(self.body, by_name[wheel], p.VELOCITY_CONTROL, targetVelocity=0.0,
                                    force=5.0, physicsClientId=client)

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured positions (rad) and velocities (rad/s) of the servo joints."""
        states = p.getJointStates(self.body, self.joint_index.tolist(), physicsClientId=self.client)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def command(self, setpoints_rad: np.ndarray, max_velocity_rad_s: np.ndarray) -> None:
        """Position control of every servo joint towards its set-point under its velocity limit."""
        for idx, target, vmax in zip(self.joint_index, setpoints_rad, max_velocity_rad_s):
            p.setJointMotorControl2(self.body, int(idx), p.POSITION_CONTROL, targetPosition=float(target),
                                    maxVelocity=float(vmax), force=20.0, positionGain=0.3, velocityGain=1.0,
                                    physicsClientId=self.client)

    def link_position(self, link: str) -> np.ndarray:
        """World position of a link's frame (m); the base sits at the world origin."""
        state = p.getLinkState(self.body, self.link_index[link], computeForwardKinematics=True,
                               physicsClientId=self.client)
        return np.array(state[4])

    def end_effectors(self) -> dict[str, list[float]]:
        """Both palm centres in the base frame (m)."""
        base, _ = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        return {arm: (self.link_position(link) - np.array(base)).round(5).tolist()
                for arm, link in END_EFFECTOR_LINK.items()}
