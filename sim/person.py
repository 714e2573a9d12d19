"""The simulated person built from primitives: legs, torso, head, arms and a blue glove on the right hand."""
from __future__ import annotations

import numpy as np
import pybullet as p

from sim.room import body, z_to

SHIRT = (0.70, 0.30, 0.22, 1)
TROUSERS = (0.28, 0.27, 0.25, 1)
SKIN = (0.90, 0.72, 0.58, 1)
GLOVE = (0.10, 0.20, 0.90, 1)
GLOVE_RADIUS_M = 0.05
ARM_SEGMENT_M = 0.34
SHOULDER = np.array([0.0, 0.22, 1.38])  # the right shoulder in the person frame (+y = person's right)


class PersonBody:
    """The bodies of the person; ``pose(base, hand)`` moves them (base = world x, y of the feet)."""

    def __init__(self, client: int) -> None:
        self.client = client
        c = client
        self.parts = {
            "leg_r": body(c, p.GEOM_BOX, (0.08, 0.08, 0.42), (0, 0, -5), TROUSERS),
            "leg_l": body(c, p.GEOM_BOX, (0.08, 0.08, 0.42), (0, 0, -5), TROUSERS),
            "torso": body(c, p.GEOM_BOX, (0.11, 0.21, 0.28), (0, 0, -5), SHIRT),
            "head": body(c, p.GEOM_SPHERE, (0.11,), (0, 0, -5), SKIN),
            "arm_l": body(c, p.GEOM_CYLINDER, (0.045, 0.30), (0, 0, -5), SHIRT),
            "upper_r": body(c, p.GEOM_CYLINDER, (0.045, ARM_SEGMENT_M / 2), (0, 0, -5), SHIRT),
            "fore_r": body(c, p.GEOM_CYLINDER, (0.04, ARM_SEGMENT_M / 2), (0, 0, -5), SKIN),
        }
        self.glove = body(c, p.GEOM_SPHERE, (GLOVE_RADIUS_M,), (0, 0, -5), GLOVE)
        self.ids = set(self.parts.values()) | {self.glove}
        self.glove_world = np.zeros(3)

    def _place(self, name: str, pos, orn=(0, 0, 0, 1)) -> None:
        p.resetBasePositionAndOrientation(self.parts[name], list(pos), list(orn), physicsClientId=self.client)

    def _segment(self, name: str, a: np.ndarray, b: np.ndarray) -> None:
        self._place(name, (a + b) / 2, z_to(b - a))

    def hide(self) -> None:
        """Out of the room (under the floor): the person has not entered yet."""
        for pid in self.ids:
            p.resetBasePositionAndOrientation(pid, [0, 0, -5], [0, 0, 0, 1], physicsClientId=self.client)
        self.glove_world = np.array([0.0, 0.0, -5.0])

    def pose(self, base_xy: tuple[float, float], hand_rel: np.ndarray, t_s: float, walking: bool,
             yaw_rad: float = 0.0) -> None:
        """Person frame -> world, turned by ``yaw_rad`` about z: at yaw 0 the person faces the robot
        along -x, the person frame's +x is world +x (away from the robot) and its +y (their right) world +y."""
        origin = np.array([base_xy[0], base_xy[1], 0.0])
        yaw = float(yaw_rad)
        rot = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
        orn = p.getQuaternionFromEuler([0.0, 0.0, yaw])

        def at(offset) -> np.ndarray:
            return origin + rot @ np.asarray(offset, dtype=float)

        bob = 0.015 * np.sin(2 * np.pi * 1.8 * t_s) if walking else 0.0
        swing = 0.12 * np.sin(2 * np.pi * 0.9 * t_s) if walking else 0.0
        self._place("leg_r", at([swing, 0.1, 0.42]), orn)
        self._place("leg_l", at([-swing, -0.1, 0.42]), orn)
        self._place("torso", at([0, 0, 1.12 + bob]), orn)
        self._place("head", at([0, 0, 1.55 + bob]))
        shoulder_l = at([0.0, -0.25, 1.36 + bob])
        self._segment("arm_l", shoulder_l, shoulder_l + rot @ np.array([0.03 - swing, -0.04, -0.6]))
        shoulder = at(SHOULDER + [0, 0, bob])
        hand = at(hand_rel)
        self._segment("upper_r", shoulder, elbow := self._elbow(shoulder, hand, rot @ np.array([0.0, 0.4, -1.0])))
        self._segment("fore_r", elbow, hand)
        p.resetBasePositionAndOrientation(self.glove, hand.tolist(), [0, 0, 0, 1], physicsClientId=self.client)
        self.glove_world = hand

    @staticmethod
    def _elbow(shoulder: np.ndarray, hand: np.ndarray, hint: np.ndarray) -> np.ndarray:
        """Two-link arm: the elbow below and outside the shoulder-hand line (towards ``hint``)."""
        d = hand - shoulder
        dist = float(np.linalg.norm(d)) or 1e-6
        mid = shoulder + d / 2
        out = max(ARM_SEGMENT_M ** 2 - (dist / 2) ** 2, 0.0) ** 0.5
        perp = hint - d * (np.dot(hint, d) / dist ** 2)
        n = np.linalg.norm(perp)
        return mid + (perp / n * out if n > 1e-9 else 0.0)
