"""The panorama memory: a view rendered from it at any pan and tilt matches the camera's own image of the room."""
from __future__ import annotations

import math

import cv2
import numpy as np

from common.camera import CameraModel
from common.config.perception import SensingConfig
from sensing_cpu.human_search import HumanSearch
from sensing_cpu.sphere import Sphere, rotation

W, H, HFOV_DEG = 160, 120, 60.0


def room_by_direction(sphere: Sphere) -> np.ndarray:
    """A panorama painted smoothly by azimuth and elevation."""
    rows, cols = sphere.shape
    x = (np.arange(cols) + 0.5 - cols / 2) / sphere.fa
    y = (np.arange(rows) + 0.5 - rows / 2) / sphere.f
    a, e = np.meshgrid(x, y)
    grey = 127 + 50 * np.sin(a * 9) + 40 * np.sin(e * 11 + 1.0) + 20 * np.sin((a + e) * 23)
    return np.repeat(grey[..., None], 3, axis=2).astype(np.float32)


def camera_image(sphere: Sphere, pano: np.ndarray, pose) -> np.ndarray:
    """What a camera turned to ``pose`` sees: each pixel's ray, turned into the room, looked up by direction."""
    j, i = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    ray = np.stack([(j + 0.5 - W / 2) / sphere.f, (i + 0.5 - H / 2) / sphere.f, np.ones_like(j)], -1) @ rotation(pose).T
    a = np.arctan2(ray[..., 0], ray[..., 2])
    e = np.arctan2(ray[..., 1], np.hypot(ray[..., 0], ray[..., 2]))
    rows, cols = sphere.shape
    mx = (cols / 2 + sphere.fa * a - 0.5).astype(np.float32)
    my = (rows / 2 + sphere.f * e - 0.5).astype(np.float32)
    return cv2.remap(pano, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)


def test_a_view_at_any_pan_and_tilt_is_the_panorama_turned():
    sphere = Sphere(CameraModel(HFOV_DEG, W, H), 1.0)
    pano = room_by_direction(sphere)
    for pose in [(0.0, 0.0), (0.6, -0.25), (-1.1, 0.3), (0.3, 0.5)]:
        rendered = cv2.remap(pano, *sphere.view_maps(pose), cv2.INTER_LINEAR)
        assert np.abs(rendered - camera_image(sphere, pano, pose)).max() < 1.0, pose


def test_panorama_maps_invert_the_view_maps():
    """A view pixel sent into the panorama and back lands where it started (to a tenth of a pixel)."""
    sphere = Sphere(CameraModel(HFOV_DEG, W, H), 1.0)
    pose = (0.7, -0.3)
    mx, my = sphere.view_maps(pose)
    rect = Sphere.footprint((mx, my))
    assert sphere.contains(rect)
    u, v, inside = sphere.panorama_maps(pose, rect)
    x0, y0 = rect[0], rect[1]
    for j, i in [(5, 5), (80, 60), (150, 110), (20, 100)]:
        px, py = mx[i, j] - x0, my[i, j] - y0
        c, r = int(round(px)), int(round(py))
        assert inside[r, c]
        # Bilinear between the four neighbours of the panorama position.
        back_u = cv2.getRectSubPix(u, (1, 1), (float(px), float(py)))[0, 0]
        back_v = cv2.getRectSubPix(v, (1, 1), (float(px), float(py)))[0, 0]
        assert math.hypot(back_u - j, back_v - i) < 0.1, (j, i, back_u, back_v)


def test_a_turn_past_half_a_circle_rolls_the_panorama_instead_of_relearning():
    """Turning 3.6 rad (a base turn, say) rolls the all-round panorama: nothing relearnt, nobody seen in a still room."""
    sphere = Sphere(CameraModel(HFOV_DEG, W, H), 1.0)
    pano = room_by_direction(sphere)  # whole-number frequencies: the painted room closes on itself
    search = HumanSearch(SensingConfig())
    seen = []
    for k in range(90):  # 0 .. 3.6 rad to the right at 0.04 rad a frame, slightly tilted
        image = np.clip(camera_image(sphere, pano, (0.04 * k, -0.1)), 0, 255).astype(np.uint8)
        seen.append(search.update(image))
    assert search.relearns == 0 and search.recentres >= 1
    assert all(p is None for p in seen)
