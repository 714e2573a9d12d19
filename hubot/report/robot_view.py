"""The robot seen from outside: the sim's URDF in our own PyBullet DIRECT client, posed from truth joints.

The report does not ask the running sim for pictures (it has stopped by then): it loads
``sim/urdf/hubot.urdf`` into a private client, sets every joint the truth names and renders
with TinyRenderer from a fixed camera in front of the robot, to its left, over a painted backdrop.
"""
from __future__ import annotations

import numpy as np
import pybullet as p

from sim.robot import load_posable

EYE, TARGET, UP = (1.7, 0.7, 1.2), (0.0, 0.15, 0.6), (0.0, 0.0, 1.0)
FOV_DEG = 45.0


class RobotView:
    """Renders the robot in a pose; use as a context manager (the PyBullet client is closed)."""

    def __init__(self, width: int = 320, height: int = 240) -> None:
        self.width, self.height = width, height
        self.client, self.body = load_posable()
        self.joint_of = {p.getJointInfo(self.body, i, physicsClientId=self.client)[1].decode(): i
                         for i in range(p.getNumJoints(self.body, physicsClientId=self.client))}
        self.view = p.computeViewMatrix(EYE, TARGET, UP)
        self.proj = p.computeProjectionMatrixFOV(FOV_DEG, width / height, 0.05, 10.0)
        # A painted wall and floor where no robot pixel is: a rendered floor costs TinyRenderer ~8x the time.
        self._backdrop = np.empty((height, width, 3), dtype=np.uint8)
        self._backdrop[:] = (236, 236, 232)
        self._backdrop[int(height * 0.72):] = (200, 196, 188)

    def render(self, joints_rad: dict[str, float]) -> np.ndarray:
        """An RGB (h, w, 3) uint8 image of the robot with the named joints at these angles."""
        for name, angle in joints_rad.items():
            idx = self.joint_of.get(name)
            if idx is not None:
                p.resetJointState(self.body, idx, float(angle), physicsClientId=self.client)
        _, _, rgba, _, seg = p.getCameraImage(self.width, self.height, self.view, self.proj,
                                              renderer=p.ER_TINY_RENDERER, physicsClientId=self.client)
        rgb = np.reshape(np.asarray(rgba, dtype=np.uint8), (self.height, self.width, 4))[:, :, :3].copy()
        empty = np.reshape(np.asarray(seg), (self.height, self.width)) < 0
        rgb[empty] = self._backdrop[empty]
        return rgb

    def close(self) -> None:
        if self.client is not None:
            p.disconnect(self.client)
            self.client = None

    def __enter__(self) -> "RobotView":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
