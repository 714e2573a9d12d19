"""The PyBullet Hubot: load the URDF, map joints, command them, read them back, drive the base."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet as p

from common.joints import END_EFFECTOR_LINK, JOINTS, NEUTRAL_POSE_RAD, WHEELS

URDF_PATH = Path(__file__).with_name("urdf") / "hubot.urdf"
#: The wheel servos' motor torque (N m): enough to reach any commanded speed of a free-spinning wheel.
WHEEL_FORCE_NM = 5.0


def load_posable() -> tuple[int, int]:
    """(client, body): the URDF with a fixed base in a private PyBullet DIRECT client, to pose and render
    (the report's robot view, the live viewer's 3D robot); the client is closed if the load fails."""
    client = p.connect(p.DIRECT)
    try:
        return client, p.loadURDF(str(URDF_PATH), useFixedBase=True, physicsClientId=client)
    except p.error:
        p.disconnect(client)
        raise


def wheel_geometry(urdf_path: Path = URDF_PATH) -> tuple[float, float]:
    """Wheel radius (m) and track, the distance between the wheel centres (m), read from the URDF."""
    root = ET.parse(urdf_path).getroot()
    links = {el.get("name"): el for el in root.iter("link")}
    joints = {el.get("name"): el for el in root.iter("joint")}
    radius = float(links[WHEELS[0].name].find("collision/geometry/cylinder").get("radius"))
    ys = [float(joints[f"{w.name}_joint"].find("origin").get("xyz").split()[1]) for w in WHEELS]
    return radius, abs(ys[0] - ys[1])


class SimRobot:
    """One Hubot in a PyBullet client: the servo joints in joint-table order, the wheels in ``WHEELS`` order.

    The base is fixed to the floor (arm reactions cannot tip it); the wheels spin without
    touching it and differential-drive kinematics move the fixed base's pose each step.
    """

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
        self.wheel_index = np.array([by_name[f"{w.name}_joint"] for w in WHEELS])
        self.link_index = links
        self.max_velocity = np.array([j.max_velocity_rad_s for j in JOINTS])
        self.wheel_radius_m, self.track_m = wheel_geometry()
        self.base_xy = np.array(base_position[:2], dtype=float)
        self.base_z = float(base_position[2])
        self.base_yaw_rad = 0.0
        for j, idx in zip(JOINTS, self.joint_index):
            p.resetJointState(self.body, int(idx), NEUTRAL_POSE_RAD[j.name], physicsClientId=client)
        for idx in self.wheel_index:
            # The wheels never touch the floor: the base pose comes from the kinematics below.
            p.setCollisionFilterGroupMask(self.body, int(idx), 0, 0, physicsClientId=client)
        self.command_wheels(np.zeros(len(WHEELS)))

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured positions (rad) and velocities (rad/s) of the servo joints."""
        states = p.getJointStates(self.body, self.joint_index.tolist(), physicsClientId=self.client)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def read_wheels(self) -> np.ndarray:
        """Measured wheel velocities (rad/s), ``WHEELS`` order."""
        states = p.getJointStates(self.body, self.wheel_index.tolist(), physicsClientId=self.client)
        return np.array([s[1] for s in states])

    def command(self, setpoints_rad: np.ndarray, max_velocity_rad_s: np.ndarray) -> None:
        """Position control of every servo joint towards its set-point under its velocity limit."""
        for idx, target, vmax in zip(self.joint_index, setpoints_rad, max_velocity_rad_s):
            p.setJointMotorControl2(self.body, int(idx), p.POSITION_CONTROL, targetPosition=float(target),
                                    maxVelocity=float(vmax), force=20.0, positionGain=0.3, velocityGain=1.0,
                                    physicsClientId=self.client)

    def command_wheels(self, velocities_rad_s: np.ndarray) -> None:
        """Velocity control of the two wheels."""
        for idx, v in zip(self.wheel_index, velocities_rad_s):
            p.setJointMotorControl2(self.body, int(idx), p.VELOCITY_CONTROL, targetVelocity=float(v),
                                    force=WHEEL_FORCE_NM, physicsClientId=self.client)

    def drive_base(self, dt_s: float, wheel_velocities_rad_s: np.ndarray | None = None) -> None:
        """Move the base by differential-drive kinematics from the wheel velocities over ``dt_s``.

        v = r (w_r + w_l) / 2 forward, yaw rate = r (w_r - w_l) / track (the right wheel at -y);
        both wheel axes point along +y, so a positive wheel velocity rolls forward.
        """
        w = self.read_wheels() if wheel_velocities_rad_s is None else wheel_velocities_rad_s
        w_r, w_l = float(w[0]), float(w[1])
        v = self.wheel_radius_m * (w_r + w_l) / 2.0
        yaw_rate = self.wheel_radius_m * (w_r - w_l) / self.track_m
        if v == 0.0 and yaw_rate == 0.0:
            return
        mid_yaw = self.base_yaw_rad + 0.5 * yaw_rate * dt_s  # midpoint rule: exact for constant arcs to O(dt^3)
        self.base_xy += v * dt_s * np.array([math.cos(mid_yaw), math.sin(mid_yaw)])
        self.base_yaw_rad = math.remainder(self.base_yaw_rad + yaw_rate * dt_s, 2.0 * math.pi)
        p.resetBasePositionAndOrientation(self.body, [*self.base_xy.tolist(), self.base_z],
                                          p.getQuaternionFromEuler([0.0, 0.0, self.base_yaw_rad]),
                                          physicsClientId=self.client)

    def base_pose(self) -> dict[str, float]:
        """The base's pose on the floor: x, y (m) and yaw (rad, counter-clockwise from the world x axis)."""
        return {"x_m": round(float(self.base_xy[0]), 5), "y_m": round(float(self.base_xy[1]), 5),
                "yaw_rad": round(self.base_yaw_rad, 5)}

    def link_position(self, link: str) -> np.ndarray:
        """World position of a link's frame (m)."""
        state = p.getLinkState(self.body, self.link_index[link], computeForwardKinematics=True,
                               physicsClientId=self.client)
        return np.array(state[4])

    def end_effectors(self) -> dict[str, list[float]]:
        """Both palm centres in the base frame (m), whatever the base's pose."""
        base, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return {arm: (rot.T @ (self.link_position(link) - np.array(base))).round(5).tolist()
                for arm, link in END_EFFECTOR_LINK.items()}
