"""The robot as a 3D scene: the sim's URDF posed by forward kinematics, as ``foxglove.SceneUpdate`` primitives.

The URDF (``sim/urdf/hubot.urdf``) is made of boxes, cylinders and spheres only, so each link's
visual becomes one Foxglove primitive in the ``base`` frame: a viewer needs no URDF file, no
asset server and no transform tree, and a recording draws the robot by itself. The poses come
from a private PyBullet DIRECT client (no physics is stepped), as ``hubot/report/robot_view.py`` does.
"""
from __future__ import annotations

import pybullet as p
from foxglove import messages as fm

from common.joints import END_EFFECTOR_LINK
from hubot.view.topics import FRAME
from sim.robot import load_posable

_BOX, _SPHERE, _CYLINDER = p.GEOM_BOX, p.GEOM_SPHERE, p.GEOM_CYLINDER


def _pose(pos, quat) -> fm.Pose:
    return fm.Pose(position=fm.Vector3(x=pos[0], y=pos[1], z=pos[2]),
                   orientation=fm.Quaternion(x=quat[0], y=quat[1], z=quat[2], w=quat[3]))


class RobotModel:
    """Forward kinematics of the URDF: link poses and the hands' positions for a set of joint angles."""

    def __init__(self) -> None:
        self.client, self.body = load_posable()
        n = p.getNumJoints(self.body, physicsClientId=self.client)
        infos = [p.getJointInfo(self.body, i, physicsClientId=self.client) for i in range(n)]
        self.joint_index = {info[1].decode(): i for i, info in enumerate(infos)}
        self.link_index = {info[12].decode(): i for i, info in enumerate(infos)}
        self.link_name = {i: name for name, i in self.link_index.items()} | {-1: "base"}
        self.visuals = [(v[1], v[2], v[3], v[5], v[6], v[7])
                        for v in p.getVisualShapeData(self.body, physicsClientId=self.client)]

    def set_joints(self, joints_rad: dict[str, float]) -> None:
        """Pose the model; names it does not know are ignored."""
        for name, angle in joints_rad.items():
            idx = self.joint_index.get(name)
            if idx is not None:
                p.resetJointState(self.body, idx, float(angle), physicsClientId=self.client)

    def _link_pose(self, link: int):
        if link < 0:
            return p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        state = p.getLinkState(self.body, link, computeForwardKinematics=True, physicsClientId=self.client)
        return state[4], state[5]  # the URDF link frame

    def hands(self) -> dict[str, tuple[float, float, float]]:
        """Each hand's position (m, base frame) in the current pose."""
        return {arm: tuple(self._link_pose(self.link_index[link])[0]) for arm, link in END_EFFECTOR_LINK.items()}

    def entity(self, timestamp: fm.Timestamp) -> fm.SceneEntity:
        """The whole robot in the current pose, one primitive per link visual."""
        cubes, spheres, cylinders = [], [], []
        for link, geom, dims, local_pos, local_quat, rgba in self.visuals:
            pos, quat = self._link_pose(link)
            wpos, wquat = p.multiplyTransforms(pos, quat, local_pos, local_quat)
            pose, color = _pose(wpos, wquat), fm.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
            if geom == _BOX:
                cubes.append(fm.CubePrimitive(pose=pose, size=fm.Vector3(x=dims[0], y=dims[1], z=dims[2]), color=color))
            elif geom == _SPHERE:
                d = 2 * dims[0]
                spheres.append(fm.SpherePrimitive(pose=pose, size=fm.Vector3(x=d, y=d, z=d), color=color))
            elif geom == _CYLINDER:
                d = 2 * dims[1]
                cylinders.append(fm.CylinderPrimitive(pose=pose, size=fm.Vector3(x=d, y=d, z=dims[0]),
                                                      bottom_scale=1.0, top_scale=1.0, color=color))
        return fm.SceneEntity(timestamp=timestamp, frame_id=FRAME, id="robot", cubes=cubes, spheres=spheres,
                              cylinders=cylinders)

    def close(self) -> None:
        if self.client is not None:
            p.disconnect(self.client)
            self.client = None
