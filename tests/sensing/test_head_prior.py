"""The head's measured pose as the memory's prior: look-up, validation, and a bare room it keeps registered."""
from __future__ import annotations

import json
import math
import threading
import time

import numpy as np
import pytest

from common.camera import CameraModel
from common.config.perception import SensingConfig
from common.errors import MessageError
from common.messages import HeadPose
from sensing_cpu.head_prior import HeadPrior
from sensing_cpu.human_search import HumanSearch
from sensing_cpu.sphere import Sphere
from test_sphere import H, HFOV_DEG, W, camera_image


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_prior_interpolates_by_arrival_time_and_goes_stale():
    clock = Clock()
    prior = HeadPrior(lag_s=0.0, clock=clock)
    assert prior.for_frame(clock()) is None
    prior.add(HeadPose(pan_rad=0.0, tilt_rad=0.0))
    clock.t += 0.1
    prior.add(HeadPose(pan_rad=-0.2, tilt_rad=0.1, age_s=0.0))  # pan + left: azimuth + right
    assert prior.at(100.05) == pytest.approx((0.1, 0.05))
    assert prior.for_frame(clock()) == pytest.approx((0.2, 0.1))
    clock.t += 1.0
    assert prior.for_frame(clock()) is None  # nothing recent: no prior


def test_prior_takes_the_age_off_and_adds_the_base_turn():
    clock = Clock()
    prior = HeadPrior(lag_s=0.05, clock=clock)
    prior.add(HeadPose(pan_rad=0.1, tilt_rad=-0.2, base_yaw_rad=0.3, age_s=0.05))
    assert prior.for_frame(clock()) == pytest.approx((-0.4, -0.2))


def test_an_azimuth_past_pi_is_unwrapped_against_the_last_one():
    clock = Clock()
    prior = HeadPrior(lag_s=0.0, clock=clock)
    prior.add(HeadPose(pan_rad=0.0, tilt_rad=0.0, base_yaw_rad=3.1))
    clock.t += 0.02
    prior.add(HeadPose(pan_rad=0.0, tilt_rad=0.0, base_yaw_rad=-3.1))  # the odometry wrapped at +-pi
    assert prior.for_frame(clock())[0] == pytest.approx(-3.1 - (2 * math.pi - 6.2))


def test_past_the_newest_pose_a_turning_head_is_extrapolated_for_a_moment():
    clock = Clock()
    prior = HeadPrior(lag_s=0.0, clock=clock)
    prior.add(HeadPose(pan_rad=0.0, tilt_rad=0.0))
    clock.t += 0.02
    prior.add(HeadPose(pan_rad=-0.04, tilt_rad=0.02))  # 2 rad/s to the right, 1 rad/s down
    assert prior.at(clock.t + 0.01) == pytest.approx((0.06, 0.03))
    assert prior.at(clock.t + 0.2) == pytest.approx((0.14, 0.07))  # carried on for 0.05 s at most


def test_a_frame_waits_for_the_pose_of_its_moment_while_the_head_turns():
    prior = HeadPrior(lag_s=0.0)  # the real clock: the pose comes from another thread
    now = time.monotonic()
    prior.add(HeadPose(pan_rad=0.0, tilt_rad=0.0, age_s=0.04))
    prior.add(HeadPose(pan_rad=-0.02, tilt_rad=0.0, age_s=0.02))  # turning; the newest is 15 ms before the frame
    frame_s = now - 0.005

    def send_the_next_pose():  # the pose after the frame: the head sped up (extrapolating would say 0.035)
        prior.add(HeadPose(pan_rad=-0.06, tilt_rad=0.0, age_s=time.monotonic() - now))
    sender = threading.Thread(target=send_the_next_pose)
    sender.start()
    try:
        azimuth, _ = prior.for_frame(frame_s, wait_s=5.0)
    finally:
        sender.join(5)
    assert azimuth == pytest.approx(0.05, abs=2e-3)  # between the poses either side of the frame


def test_a_still_head_never_waits():
    prior = HeadPrior(lag_s=0.0)
    prior.add(HeadPose(pan_rad=0.1, tilt_rad=0.0, age_s=0.04))
    prior.add(HeadPose(pan_rad=0.1, tilt_rad=0.0, age_s=0.02))
    before = time.monotonic()
    assert prior.for_frame(before + 0.01, wait_s=5.0) == pytest.approx((-0.1, 0.0))
    assert time.monotonic() - before < 2.5  # far inside the 5 s it would have waited


@pytest.mark.parametrize("payload, says", [
    ({"pan_rad": "left", "tilt_rad": 0.0}, "pan_rad"),
    ({"pan_rad": 0.0, "tilt_rad": 7.0}, "tilt_rad"),
    ({"pan_rad": 0.0, "tilt_rad": 0.0, "age_s": -1.0}, "age_s"),
    ({"pan_rad": 0.0}, "tilt_rad"),
])
def test_a_bad_head_pose_is_rejected_with_what_was_wrong(payload, says):
    with pytest.raises(MessageError, match=says):
        HeadPose.decode(json.dumps(payload))
    with pytest.raises(MessageError):
        HeadPose.decode(b'{"pan_rad": NaN, "tilt_rad": 0}')


def bare_room(sphere: Sphere) -> np.ndarray:
    """Flat walls, floor and ceiling: a few straight edges and nothing else to register on."""
    rows, cols = sphere.shape
    az = (np.arange(cols) + 0.5 - cols / 2) / sphere.fa
    el = (np.arange(rows) + 0.5 - rows / 2) / sphere.f
    a, e = np.meshgrid(az, el)
    room = np.where(np.cos(2 * a) > 0, 150.0, 120.0)    # four walls in two shades
    room = np.where(e > 0.25 + 0.05 * np.sin(2 * a), 170.0, room)  # the floor
    room = np.where(e < -0.55, 245.0, room)             # the ceiling
    return np.repeat(room[..., None], 3, axis=2).astype(np.float32)


def test_with_the_head_pose_a_fast_pan_over_bare_walls_keeps_the_memory_registered():
    sphere = Sphere(CameraModel(HFOV_DEG, W, H), 1.0)
    pano = bare_room(sphere)
    search = HumanSearch(SensingConfig())
    seen, errors = [], []
    for k in range(120):  # 0 .. 3.6 rad, 0.6 then 1.2 rad/s (a head pan, then a base turn), tilting 0 .. -0.24 and back
        pose = (0.02 * k if k < 60 else 1.2 + 0.04 * (k - 60), -0.24 * math.sin(math.pi * k / 60))
        image = camera_image(sphere, pano, pose).clip(0, 255).astype(np.uint8)
        seen.append(search.update(image, head=pose))
        errors.append(math.hypot(search.pose[0] + search.rolled_rad - pose[0], search.pose[1] - pose[1]) * sphere.f)
    assert all(p is None for p in seen), [i for i, p in enumerate(seen) if p is not None]
    assert search.recentres >= 1 and search.relearns == 0
    assert max(errors[1:]) < 1.5, max(errors[1:])
