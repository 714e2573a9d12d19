"""The robot's head camera: TinyRenderer images from the camera link's pose, and the same projection for truth.

The lens is the shared ``common.camera.CameraModel``; the PyBullet matrices are built from it,
and ``project`` agrees with the model's pinhole up to TinyRenderer's pixel grid (``RENDER_OFFSET_PX``).
"""
from __future__ import annotations

import numpy as np
import pybullet as p

from common.camera import CameraModel
from sim.robot import SimRobot

NEAR_M, FAR_M = 0.03, 12.0
#: Where ``project`` puts a point (continuous pixels: pixel j spans [j, j+1)) minus where the
#: model's pinhole does (``CameraModel.project`` + 0.5): TinyRenderer centres pixel column j at
#: (ndc_x + 1) W / 2 and row r at (1 - ndc_y) H / 2 - 1, half a pixel right of and above the model's.
RENDER_OFFSET_PX = (0.5, -0.5)


class HeadCamera:
    """Renders what the camera link sees (x forward, z up in the link frame); projects world points to pixels."""

    def __init__(self, client: int, robot: SimRobot, model: CameraModel) -> None:
        self.client, self.robot, self.model = client, robot, model
        self.width, self.height = model.width_px, model.height_px
        self.link = robot.link_index["camera_link"]
        self.vfov_deg, self.focal_px = model.vfov_deg, model.focal_px
        self.proj = p.computeProjectionMatrixFOV(self.vfov_deg, self.width / self.height, NEAR_M, FAR_M,
                                                 physicsClientId=client)
        self._proj_m = np.array(self.proj, dtype=float).reshape(4, 4).T
        self.view = None
        self._view_m = np.eye(4)
        self.eye = np.zeros(3)

    def update_pose(self) -> None:
        """Read the camera link's pose (so a panned head pans the view) and rebuild the view matrix."""
        state = p.getLinkState(self.robot.body, self.link, computeForwardKinematics=True, physicsClientId=self.client)
        pos, orn = np.array(state[4]), state[5]
        rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        forward, up = rot[:, 0], rot[:, 2]
        self.eye = pos
        self.view = p.computeViewMatrix(pos.tolist(), (pos + forward).tolist(), up.tolist(), physicsClientId=self.client)
        self._view_m = np.array(self.view, dtype=float).reshape(4, 4).T

    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """RGB (h, w, 3) uint8 and the segmentation mask (body unique ids, -1 for nothing)."""
        _, _, rgba, _, seg = p.getCameraImage(
            self.width, self.height, self.view, self.proj, renderer=p.ER_TINY_RENDERER, shadow=0,
            lightDirection=[-1.0, 0.4, 2.0], lightAmbientCoeff=0.6, lightDiffuseCoeff=0.45,
            lightSpecularCoeff=0.0, physicsClientId=self.client)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3]
        return np.ascontiguousarray(rgb), np.asarray(seg, dtype=np.int32).reshape(self.height, self.width)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (n, 2) (u right, v down; pixel j spans [j, j+1)) and depth (m) of world points."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        hom = np.c_[pts, np.ones(len(pts))]
        cam = hom @ self._view_m.T
        clip = cam @ self._proj_m.T
        ndc = clip[:, :3] / clip[:, 3:4]
        # TinyRenderer puts pixel column j's centre at (ndc_x + 1) W / 2 = j and row r's at
        # (ndc_y + 1) H / 2 = H - 1 - r; shift by half a pixel to "pixel j spans [j, j+1)".
        u = (ndc[:, 0] + 1.0) * 0.5 * self.width + 0.5
        v = (1.0 - ndc[:, 1]) * 0.5 * self.height - 0.5
        return np.stack([u, v], axis=1), -cam[:, 2]
