"""The one camera model: its pinhole, the one config key for its field of view, and every user of it agreeing."""
from __future__ import annotations

import math

import numpy as np
import pytest

from common.camera import CameraModel
from common.config import MOVED_KEYS, SECTIONS, load_config
from common.config.perception import SensingConfig
from common.errors import ConfigError
from motion_cpu.behaviour.head_servo import HeadServo
from sensing_cpu.human_search import HumanSearch
from sensing_cpu.sphere import Sphere

OLD_KEYS = ["sensing.camera_hfov_deg", "search.camera_hfov_deg", "sim.camera_fov_deg"]


# --- the pinhole ---
def test_focal_length_principal_point_and_vertical_view_of_the_default_camera():
    cam = CameraModel(60.0, 160, 120)
    assert cam.focal_px == pytest.approx(138.564, abs=1e-3)  # 80 / tan(30 deg)
    assert (cam.cx, cam.cy) == (80.0, 60.0)
    assert cam.vfov_deg == pytest.approx(math.degrees(2 * math.atan(60 / 138.564)), abs=1e-3)
    assert cam.vfov_deg == pytest.approx(46.83, abs=0.01)


def test_the_image_edges_are_at_half_the_field_of_view():
    """OpenCV pixels: the left edge of pixel 0 is u = -0.5, the right edge of the last pixel u = width - 0.5."""
    cam = CameraModel(70.0, 200, 100)
    left, right = cam.rays(np.array([[-0.5, 49.5], [199.5, 49.5]]))
    assert math.degrees(math.atan2(right[0], right[2])) == pytest.approx(35.0)
    assert math.degrees(math.atan2(left[0], left[2])) == pytest.approx(-35.0)
    top, bottom = cam.rays(np.array([[99.5, -0.5], [99.5, 99.5]]))
    assert 2 * math.degrees(math.atan2(bottom[1], bottom[2])) == pytest.approx(cam.vfov_deg)
    assert top[1] == pytest.approx(-bottom[1])
    assert cam.rays(np.array([cam.cx - 0.5, cam.cy - 0.5])).tolist() == pytest.approx([0.0, 0.0, 1.0])


def test_projection_round_trip():
    cam = CameraModel(60.0, 160, 120)
    uv = np.random.default_rng(0).uniform([-0.5, -0.5], [159.5, 119.5], (7, 5, 2))
    rays = cam.rays(uv)
    assert rays.shape == (7, 5, 3)
    assert np.abs(cam.project(rays) - uv).max() < 1e-9
    # Any point along the ray projects to the same pixel.
    assert np.abs(cam.project(rays * 3.7) - uv).max() < 1e-9
    points = np.array([[0.2, -0.1, 1.5], [-0.4, 0.3, 2.0]])
    back = cam.rays(cam.project(points))
    assert np.abs(back - points / points[:, 2:]).max() < 1e-12


def test_scaled_is_the_same_lens_at_another_size():
    cam = CameraModel(60.0, 160, 120)
    big = cam.scaled(320, 240)
    assert (big.width_px, big.height_px) == (320, 240)
    assert big.hfov_deg == cam.hfov_deg and big.vfov_deg == pytest.approx(cam.vfov_deg)
    assert big.focal_px == pytest.approx(2 * cam.focal_px)
    # The same direction lands on the same place of the image, in pixels of each size.
    ray = np.array([0.21, -0.13, 1.0])
    assert (big.project(ray) + 0.5).tolist() == pytest.approx((2 * (cam.project(ray) + 0.5)).tolist())


def test_a_camera_that_cannot_be_is_refused():
    for hfov in (0.0, 180.0, -10.0):
        with pytest.raises(ValueError, match="hfov_deg"):
            CameraModel(hfov, 160, 120)
    with pytest.raises(ValueError, match="image size"):
        CameraModel(60.0, 0, 120)


# --- one key for the field of view ---
def test_the_field_of_view_is_one_key():
    assert load_config(environ={}).camera.hfov_deg == 60.0
    assert load_config(overrides=["camera.hfov_deg=75"], environ={}).camera.hfov_deg == 75.0
    with pytest.raises(ConfigError, match=r"\[camera\] hfov_deg = 5"):
        load_config(overrides=["camera.hfov_deg=5"], environ={})


@pytest.mark.parametrize("old", OLD_KEYS)
def test_an_old_field_of_view_key_is_refused_naming_the_new_one(old, tmp_path):
    section, key = old.split(".")
    says = f"{old} moved to camera.hfov_deg"
    with pytest.raises(ConfigError, match=says):
        load_config(overrides=[f"{old}=70"], environ={})
    with pytest.raises(ConfigError, match=says):
        load_config(environ={f"HUBOT_{section.upper()}__{key.upper()}": "70"})
    f = tmp_path / "old.toml"
    f.write_text(f"[{section}]\n{key} = 70.0\n")
    with pytest.raises(ConfigError, match=says):
        load_config(f, environ={})


def test_every_moved_key_is_gone_and_points_at_a_key_that_exists():
    assert {f"{s}.{k}" for s, k in MOVED_KEYS} >= set(OLD_KEYS)
    for (section, key), new in MOVED_KEYS.items():
        new_section, _, new_key = new.split()[0].partition(".")  # "section.key", then maybe a hint
        assert not hasattr(SECTIONS[section](), key), f"{section}.{key} is still a key"
        assert hasattr(SECTIONS[new_section](), new_key), f"{new} is not a key"


# --- its users ---
def test_the_head_servo_and_the_sphere_turn_a_pixel_into_the_same_ray():
    """Both through the model: the servo's centroids are continuous (pixel j spans [j, j+1)), the sphere's OpenCV."""
    cam = CameraModel(75.0, 320, 240)
    servo = HeadServo(load_config(environ={}).search, cam, lambda: {})
    sphere = Sphere(cam, 1.0)
    centroids = np.array([[0.0, 0.0], [160.0, 120.0], [37.25, 201.5], [319.0, 12.0], [250.0, 130.0]])
    assert np.array_equal(sphere.rays(centroids - 0.5), cam.rays(centroids - 0.5))
    for (u, v), (x, y, z) in zip(centroids, sphere.rays(centroids - 0.5)):
        pan, tilt = servo.pixel_to_pose(float(u), float(v), 0.0, 0.0)
        # Camera x right, y down, z forward; pan + is to the left, tilt + looks down.
        assert pan == pytest.approx(math.atan2(-x, z), abs=1e-12)
        assert tilt == pytest.approx(math.atan2(y, math.hypot(x, z)), abs=1e-12)
    # The right edge of the image is half the field of view away: the servo uses the model's lens.
    pan, _ = servo.pixel_to_pose(320.0, 120.0, 0.0, 0.0)
    assert math.degrees(pan) == pytest.approx(-37.5)


@pytest.mark.parametrize("size", [(160, 120), (320, 240)])
def test_sensing_builds_the_model_from_the_key_and_each_frame_size(size):
    w, h = size
    search = HumanSearch(SensingConfig(), load_config(overrides=["camera.hfov_deg=90"], environ={}).camera.hfov_deg)
    frame = np.random.default_rng(1).integers(0, 255, (h, w, 3), dtype=np.uint8)
    search.update(frame)
    assert search._sphere.camera == CameraModel(90.0, w, h)
    assert search._sphere.f == pytest.approx(w / 2)  # tan(45 deg) = 1
