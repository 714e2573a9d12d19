"""A gesture too fast for the arm: planned smaller, played at the person's tempo, its shape kept.

End to end below the processes: the library gesture as the camera sees it -> targets ->
SSGA-2 within the joint limits (``motion_cpu.planning.fit``) -> the clip timed against the
limits (``motion_cpu.planning.timing``) -> the actuator path's limiter at the command rate ->
forward kinematics, against the glove path.
"""
from __future__ import annotations

import numpy as np
import pytest

from common.config.learning import Ssga2Config
from evaluation.fidelity import compare_paths
from evaluation.playback import commanded
from evaluation.synthetic_gestures import plane_to_image
from motion_cpu.planning.clip import Clip
from motion_cpu.planning import kinematics, ssga2
from motion_cpu.planning.fit import plan_within_limits, report
from motion_cpu.planning.timing import time_motion
from motion_cpu.planning.targets import gesture_targets
from sim.gesture_library import generate

RATE_HZ, PERIOD_S = 30.0, 0.01
CFG = Ssga2Config()


def demonstration(name: str, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    path = generate(name, duration_s=duration_s, rate_hz=RATE_HZ)
    return plane_to_image(path), np.arange(len(path)) / RATE_HZ


def played(clip: Clip) -> tuple[np.ndarray, np.ndarray]:
    """The hand path (k, 3) the servos are commanded through, and its times."""
    t = np.arange(0.0, clip.duration_s + 1e-9, PERIOD_S)
    return kinematics.forward(clip.arm, commanded(clip.arm, np.array([clip.at(x) for x in t]), PERIOD_S)), t


def plan_gesture(uv, t, arm, shrink: bool):
    targets, times = gesture_targets(uv, t, arm, config=CFG)

    def plan_for(goal, warm):
        return ssga2.plan(goal, arm, seed=1, config=CFG, times_s=times, initial=warm)
    return plan_within_limits(targets, arm, plan_for, CFG.min_scale) if shrink else (plan_for(targets, None), 1.0)


@pytest.mark.parametrize("arm", ["right", "left"])
@pytest.mark.parametrize("name", ["up_down", "wave"])
def test_a_gesture_too_fast_for_the_arm_keeps_its_shape_and_the_person_s_tempo(name, arm):
    uv, t = demonstration(name, 2.5)
    full, _ = plan_gesture(uv, t, arm, shrink=False)
    at_full = report(full, arm)
    assert at_full.lateness > CFG.timing_tolerance and at_full.too_fast > 1.0, \
        "at full size the gesture should be too fast for the arm"
    plan, scale = plan_gesture(uv, t, arm, shrink=True)
    assert CFG.min_scale <= scale < 1.0 and plan.fit.scale == scale
    assert plan.fit.lateness <= CFG.timing_tolerance and plan.fit.gave_up == "size"
    timing = time_motion(arm, plan.trajectory_rad, plan.times_s)
    assert max(timing.clip.limit_ratios()) <= 1.0  # as played: within every joint's share of its limits
    xyz, tt = played(timing.clip)
    fid = compare_paths(uv, t, xyz, tt, arm)
    assert fid.disparity <= 0.05 and fid.direction_kept, fid
    assert fid.timing_error <= 0.10, fid


def test_a_gesture_the_arm_can_follow_is_planned_at_full_size():
    uv, t = demonstration("circle_cw", 5.0)
    plan, scale = plan_gesture(uv, t, "right", shrink=True)
    assert scale == 1.0 and plan.fit.gave_up == "nothing" and plan.fit.lateness <= CFG.timing_tolerance


def test_keeping_the_size_gives_way_in_time_and_says_so():
    uv, t = demonstration("wave", 2.5)
    targets, times = gesture_targets(uv, t, "right", config=CFG)
    plan, scale = plan_within_limits(targets, "right", lambda g, w: ssga2.plan(g, "right", seed=1, times_s=times,
                                                                                 initial=w), CFG.min_scale,
                                     keep_size=True)
    assert scale == 1.0 and plan.fit.gave_up == "time" and plan.fit.duration_ratio > 1.0 + CFG.timing_tolerance
    assert plan.fit.as_event()["lateness"] == pytest.approx(plan.fit.lateness, abs=1e-3)
