"""Head visual servoing on a fake clock: signs, convergence under latency without oscillation, tracking, loss."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from common.config import load_config
from common.messages import HumanObservation
from motion_cpu.actuation.arbiter import Channel
from motion_cpu.behaviour.head_servo import HeadServo

from tests.behaviour.head_world import CAMERA, HEIGHT, WIDTH, HeadWorld, bearing_point, project


def make(world: HeadWorld, **changes) -> HeadServo:
    cfg = dataclasses.replace(load_config().search, **changes)
    servo = HeadServo(cfg, CAMERA, world.ctx.measured)
    world.arbiter.claim("test", Channel.HEAD, servo.request)
    return servo


def test_pixel_to_pose_inverts_the_camera_and_the_signs_match_the_urdf():
    servo = HeadServo(load_config().search, CAMERA, lambda: {})
    # A pixel right of centre is on the robot's right: a smaller (negative) pan looks at it.
    pan, tilt = servo.pixel_to_pose(WIDTH / 2 + 30, HEIGHT / 2, 0.0, 0.0)
    assert pan < -0.1 and abs(tilt) < 1e-9
    # A pixel below centre: tilt + (looking down).
    pan, tilt = servo.pixel_to_pose(WIDTH / 2, HEIGHT / 2 + 30, 0.0, 0.0)
    assert tilt > 0.1 and abs(pan) < 1e-9
    # From any pose, the pose returned for a point's pixel puts that point at the image centre.
    for head in [(0.3, 0.1), (-0.7, -0.3), (1.0, 0.4)]:
        point = bearing_point(head[0] + 0.25, -head[1] + 0.12)
        u, v, _ = project(point, *head)
        want = servo.pixel_to_pose(u, v, *head)
        cu, cv, _ = project(point, *want)
        assert abs(cu - WIDTH / 2) < 1e-6 and abs(cv - HEIGHT / 2) < 1e-6


@pytest.mark.parametrize("latency_s", [0.0, 0.04, 0.15])
def test_servo_converges_without_oscillating(latency_s):
    world = HeadWorld(person=lambda t: bearing_point(0.45, -0.15), latency_s=latency_s)
    servo = make(world, frame_latency_s=latency_s)
    world.run(4.0, lambda obs: servo.update(obs, world.t_s))
    du, dv = servo.error_px
    assert abs(du) <= servo.cfg.centred_px and abs(dv) <= servo.cfg.centred_px
    assert servo.centred(world.t_s)
    pans = np.array([p for _, p, _ in world.head_log])
    final = pans[-1]
    # Approaches from one side: never past the final pan by more than a pixel's angle (no overshoot, no ringing).
    assert pans.max() <= final + 1.0 / servo.focal_px
    assert servo.retargets <= 4


def test_a_wrong_latency_estimate_still_settles():
    """Frames 0.15 s old treated as 0.02 s old: targets come from the wrong pose, the gating still stops ringing."""
    world = HeadWorld(person=lambda t: bearing_point(-0.5, 0.1), latency_s=0.15)
    servo = make(world, frame_latency_s=0.02)
    world.run(6.0, lambda obs: servo.update(obs, world.t_s))
    assert servo.centred(world.t_s)


def test_servo_follows_a_person_who_steps_aside():
    where = {"az": 0.2}
    world = HeadWorld(person=lambda t: bearing_point(where["az"], 0.0))
    servo = make(world)
    world.run(3.0, lambda obs: servo.update(obs, world.t_s))
    assert servo.centred(world.t_s)
    where["az"] = -0.12  # a step to the robot's right
    world.run(0.2, lambda obs: servo.update(obs, world.t_s))
    assert not servo.centred(world.t_s)
    world.run(3.0, lambda obs: servo.update(obs, world.t_s))
    assert servo.centred(world.t_s)
    assert abs(world.pose["head_pan"] - (-0.12)) < 0.05


def test_a_slowly_walking_person_stays_near_the_centre():
    world = HeadWorld(person=lambda t: bearing_point(-0.6 + 0.12 * t, 0.0))
    servo = make(world)
    errors = []
    world.run(2.0, lambda obs: servo.update(obs, world.t_s))
    world.run(6.0, lambda obs: (servo.update(obs, world.t_s), errors.append(servo.error_px[0])))
    assert max(abs(e) for e in errors) < 15.0
    assert abs(world.pose["head_pan"] - (-0.6 + 0.12 * world.t_s)) < 0.1


def _walk_past(speed_rad_s: float, **changes) -> tuple[HeadServo, HeadWorld, float]:
    """A person walking from bearing -0.9 to +0.9 at ``speed_rad_s`` with the search's ticks (pursuit);
    the servo, the world and the longest time the person went unseen while walking."""
    world = HeadWorld(person=lambda t: bearing_point(min(0.9, -0.9 + speed_rad_s * max(0.0, t - 1.0)), 0.0))
    servo = make(world, **changes)
    world.pose["head_pan"] = -0.9
    servo.aim(-0.9, 0.0)
    unseen = [0.0]

    def tick(t):
        servo.pursue(t)
        if t > 1.5:
            unseen[0] = max(unseen[0], servo.lost_for_s(t))
    world.run(1.0 + 1.8 / speed_rad_s + 4.0, lambda obs: servo.update(obs, world.t_s), tick=tick)
    return servo, world, unseen[0]


def test_a_person_walking_across_is_led_and_kept_in_view():
    """0.6 rad/s (1 m/s at 1.6 m): aiming where they were, each step lands behind them and they walk
    out of the image; led by their speed they stay in view, and end centred where they stopped."""
    servo, world, unseen = _walk_past(0.6)
    assert unseen < 1.5 < servo.cfg.lost_timeout_s
    assert servo.centred(world.t_s) and abs(world.pose["head_pan"] - 0.9) < 0.05
    servo, world, unseen = _walk_past(0.6, track_lead_s=0.0, pursue_s=0.0)
    assert unseen > servo.cfg.lost_timeout_s and abs(world.pose["head_pan"] - 0.9) > 0.5


def test_a_person_who_walked_out_of_view_is_followed_where_they_went():
    """Too fast to keep in view (0.9 rad/s): the head steps after them and finds them where they stopped."""
    servo, world, _ = _walk_past(0.9)
    assert servo.pursuit_steps >= 1 and abs(world.pose["head_pan"] - 0.9) < 0.05
    servo, world, _ = _walk_past(0.9, pursue_s=0.0)
    assert servo.pursuit_steps == 0 and abs(world.pose["head_pan"] - 0.9) > 0.5


def test_a_walking_person_who_vanishes_mid_image_is_not_pursued():
    """They stopped (a still person fades from the human search) or were hidden: the head stays."""
    def person(t):
        az = -0.9 + 0.25 * max(0.0, t - 1.0)  # walking, kept near the image centre
        return bearing_point(az, 0.0) if az < 0.0 else None
    world = HeadWorld(person=person)
    servo = make(world)
    world.pose["head_pan"] = -0.9
    servo.aim(-0.9, 0.0)
    world.run(9.0, lambda obs: servo.update(obs, world.t_s), tick=servo.pursue)
    assert servo.used > 5 and servo.pursuit_steps == 0
    assert abs(world.pose["head_pan"]) < 0.15


def test_frames_while_the_head_moves_are_not_used():
    world = HeadWorld(person=lambda t: bearing_point(0.4, 0.0), blind_while_moving=False)
    servo = make(world)
    world.run(3.0, lambda obs: servo.update(obs, world.t_s))
    assert servo.skipped_moving > 0 and servo.centred(world.t_s)


def test_lost_for_counts_from_the_last_sighting_and_reset_forgets():
    present = {"on": True}
    world = HeadWorld(person=lambda t: bearing_point(0.1, 0.0) if present["on"] else None)
    servo = make(world)
    assert servo.lost_for_s(world.t_s) == math.inf
    world.run(1.0, lambda obs: servo.update(obs, world.t_s))
    assert servo.lost_for_s(world.t_s) < 0.1
    present["on"] = False
    world.run(1.5, lambda obs: servo.update(obs, world.t_s))
    assert 1.4 <= servo.lost_for_s(world.t_s) <= 1.6
    assert not servo.centred(world.t_s) or servo.lost_for_s(world.t_s) <= servo.cfg.lost_timeout_s
    servo.reset(world.t_s)
    assert servo.lost_for_s(world.t_s) == math.inf and servo.error_px is None


def test_without_joint_states_the_servo_aims_from_its_own_target():
    servo = HeadServo(load_config().search, CAMERA, lambda: {"head_pan": None, "head_tilt": None})
    assert servo.request(0.0) == {"head_pan": 0.0, "head_tilt": 0.0}
    for k in range(servo.cfg.confirm_frames):
        assert servo.request(1.0)["head_pan"] == 0.0  # not yet confirmed
        servo.update(HumanObservation(frame=k, stamp=0.0, detected=True, bbox=[100, 40, 20, 40],
                                      centroid=[WIDTH / 2 + 40, HEIGHT / 2]), 1.0 + k / 30)
    assert servo.request(1.1)["head_pan"] < -0.1


def test_one_frame_phantoms_and_jumps_do_not_move_the_head():
    """Every 4th frame the human search reports a blob elsewhere (beyond jump_px): the head stays on the person."""
    rng = np.random.default_rng(3)
    world = HeadWorld(person=lambda t: bearing_point(0.0, 0.0))
    servo = make(world)
    frames = {"n": 0}

    def noisy(obs):
        frames["n"] += 1
        if obs.detected and frames["n"] % 4 == 0:
            obs = HumanObservation(frame=obs.frame, stamp=obs.stamp, detected=True, bbox=[0, 0, 10, 10],
                                   centroid=[WIDTH / 2 + float(rng.choice([-1, 1]) * rng.uniform(25, 75)),
                                             float(rng.uniform(0, HEIGHT))])
        servo.update(obs, world.t_s)

    world.run(5.0, noisy)
    assert servo.retargets == 0 and servo.unconfirmed > 0
    assert abs(world.pose["head_pan"]) < 1e-6 and servo.centred(world.t_s)


def test_targets_stay_within_the_joint_limits():
    world = HeadWorld(person=lambda t: bearing_point(2.0, 0.0, 3.0))  # beyond the pan range
    servo = make(world)
    world.arbiter.release("test")
    servo.aim(1.2, 0.0)
    world.arbiter.claim("test", Channel.HEAD, servo.request)
    world.run(4.0, lambda obs: servo.update(obs, world.t_s))
    pan, tilt = servo.target
    assert pan == pytest.approx(1.2) and -0.5 <= tilt <= 0.6

