"""The sim's head camera against the shared camera model: its truth projection and its rendered image."""
from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from common.camera import CameraModel
from sim import room
from sim.head_camera import RENDER_OFFSET_PX, HeadCamera
from sim.robot import SimRobot

#: Points in the camera frame (x right, y down, z forward, m), spread over the view.
CAMERA_POINTS = np.array([[0.0, 0.0, 1.5], [0.3, -0.2, 1.5], [-0.25, 0.15, 1.2], [0.5, 0.35, 2.5], [-0.6, -0.4, 3.0]])


@pytest.fixture
def client():
    c = p.connect(p.DIRECT)
    yield c
    p.disconnect(c)


def head_camera(client: int, model: CameraModel, pan_rad: float = 0.0, tilt_rad: float = 0.0) -> HeadCamera:
    robot = SimRobot(client)
    for joint, angle in (("head_pan", pan_rad), ("head_tilt", tilt_rad)):
        p.resetJointState(robot.body, robot.link_index[f"{joint}_link"], angle, physicsClientId=client)
    camera = HeadCamera(client, robot, model)
    camera.update_pose()
    return camera


def to_world(camera: HeadCamera, points_cam: np.ndarray) -> np.ndarray:
    """Camera-frame points to world points through the camera link's pose (link: x forward, y left, z up)."""
    state = p.getLinkState(camera.robot.body, camera.link, computeForwardKinematics=True, physicsClientId=camera.client)
    pos, rot = np.array(state[4]), np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
    link = np.stack([points_cam[:, 2], -points_cam[:, 0], -points_cam[:, 1]], axis=1)
    return pos + link @ rot.T


@pytest.mark.parametrize("model, pan, tilt", [(CameraModel(60.0, 160, 120), 0.0, 0.0),
                                              (CameraModel(60.0, 160, 120), 0.4, -0.2),
                                              (CameraModel(85.0, 321, 200), -0.7, 0.3)])
def test_the_truth_projection_is_the_model_pinhole_on_tinyrenderers_grid(client, model, pan, tilt):
    camera = head_camera(client, model, pan, tilt)
    assert camera.focal_px == model.focal_px and camera.vfov_deg == model.vfov_deg
    uv, depth = camera.project(to_world(camera, CAMERA_POINTS))
    # project() is in continuous pixels (pixel j spans [j, j+1)), the model in OpenCV's (centre of pixel j is j).
    want = model.project(CAMERA_POINTS) + 0.5 + np.array(RENDER_OFFSET_PX)
    assert np.abs(uv - want).max() < 0.01
    assert depth == pytest.approx(CAMERA_POINTS[:, 2], abs=1e-4)


def test_the_rendered_image_agrees_with_the_truth_projection(client):
    """A small ball shows where project() says (so RENDER_OFFSET_PX is the renderer's, not a fudge)."""
    model = CameraModel(60.0, 320, 240)
    camera = head_camera(client, model)
    ball = room.body(client, p.GEOM_SPHERE, (0.03,), (0, 0, -5), (0, 0, 1, 1))
    for point in CAMERA_POINTS[:3]:
        world = to_world(camera, point[None, :])
        p.resetBasePositionAndOrientation(ball, world[0].tolist(), [0, 0, 0, 1], physicsClientId=client)
        _, seg = camera.render()
        rows, cols = np.nonzero(seg == ball)
        shown = np.array([cols.mean() + 0.5, rows.mean() + 0.5])
        uv, _ = camera.project(world)
        assert np.abs(shown - uv[0]).max() < 0.25, (point, shown, uv[0])
