"""A gesture too fast for the arm where it was mapped is drawn elsewhere in reach, and never below the size floor.

Through ``learner.plan_trial``, as a trial plans: the library gesture as the camera sees it ->
targets mapped into the arm's reach -> SSGA-2 within the joint limits (moved by
``motion_cpu.planning.placement``, shrunk down to ``ssga2.min_size_cm``) -> the player's timing.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from common.config import Config
from common.config.learning import Ssga2Config
from evaluation.synthetic_gestures import plane_to_image
from motion_cpu.learning.knowledge_base import KnowledgeBase
from motion_cpu.learning.learner import ImitationLearner, plan_trial
from motion_cpu.learning.segmentation import Gesture
from motion_cpu.planning import kinematics, reach
from sim.gesture_library import generate

RATE_HZ = 30.0
IMAGE = (160, 120)


def shown(name: str, duration_s: float = 2.5, size: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    path = generate(name, duration_s=duration_s, rate_hz=RATE_HZ, size=size)
    return plane_to_image(path), np.arange(len(path)) / RATE_HZ


def planned(uv, t, arm="right", **settings):
    cfg = replace(Ssga2Config(), **settings)
    plan, scale, targets = plan_trial(cfg, IMAGE, uv, t, arm, None, None, None, 1)
    return plan, scale, targets, cfg


def extent_cm(plan, arm="right") -> float:
    return float(np.max(np.ptp(kinematics.forward(arm, plan.trajectory_rad)[:, 1:], axis=0))) * 100.0


@pytest.mark.parametrize("arm", ["right", "left"])
def test_a_wave_too_fast_in_front_of_the_shoulder_is_moved_where_the_arm_keeps_the_tempo_better(arm):
    uv, t = shown("wave")
    there, _, _, cfg = planned(uv, t, arm, place_for_tempo=False)
    moved, scale, _, _ = planned(uv, t, arm)
    assert there.fit.lateness > cfg.timing_tolerance, "the wave should be too fast where it was mapped"
    assert moved.fit.moved_m >= 0.05, moved.fit
    # A tenth of the gesture's duration less late or better, at the same size, on the targets, within reach.
    assert moved.fit.lateness <= there.fit.lateness - 0.1, (moved.fit, there.fit)
    assert moved.fit.scale == pytest.approx(there.fit.scale, abs=1e-6)
    assert moved.mean_error_m < 1e-3
    hand = kinematics.forward(arm, moved.trajectory_rad)
    assert reach.region(arm, cfg.target_plane_x_m).inside(hand[:, 1], hand[:, 2], cfg.reach_margin_m - 0.02).all()
    assert moved.fit.as_event()["moved_cm"] == pytest.approx(100.0 * moved.fit.moved_m, abs=0.06)


def test_a_gesture_the_arm_follows_where_it_was_mapped_stays_there():
    uv, t = shown("circle_cw", 5.0)
    plan, scale, targets, _ = planned(uv, t)
    assert plan.fit.moved_m == 0.0 and scale == 1.0
    hand = kinematics.forward("right", plan.trajectory_rad)
    assert np.allclose(hand.mean(axis=0), targets.mean(axis=0), atol=1e-3)


def test_shrinking_stops_at_the_size_floor_and_time_gives_way_beyond_it():
    uv, t = shown("up_down")
    floored, scale, _, cfg = planned(uv, t)
    assert extent_cm(floored) >= cfg.min_size_cm - 0.2 and scale < 1.0
    assert floored.fit.gave_up == "size and time" and floored.fit.lateness > cfg.timing_tolerance
    free, free_scale, _, _ = planned(uv, t, min_size_cm=0.0)
    assert free_scale < scale and extent_cm(free) < cfg.min_size_cm - 2.0, "without the floor it shrinks further"


def test_a_gesture_shown_small_in_the_image_is_drawn_at_the_size_floor():
    # A person far from the camera draws small in the image: the robot still draws it min_size_cm across.
    uv, t = shown("circle_cw", 5.0, size=0.25)  # 18 px across, slow: nothing to give up
    plan, scale, targets, cfg = planned(uv, t)
    mapped_cm = float(np.max(np.ptp(targets[:, 1:], axis=0))) * 100.0
    assert mapped_cm == pytest.approx(cfg.min_size_cm, abs=0.1) and scale == 1.0
    assert extent_cm(plan) == pytest.approx(cfg.min_size_cm, abs=0.3)
    # With no floor, the image's scale alone: about 8 cm.
    small, _, _, _ = planned(uv, t, min_size_cm=0.0)
    assert extent_cm(small) < 0.5 * cfg.min_size_cm


def test_a_repetition_is_drawn_where_its_node_s_best_was_drawn(tmp_path):
    uv, t = shown("wave")
    gesture = Gesture(path_uv=uv, timestamps_s=t, first_frame=0, last_frame=len(t) - 1)
    with KnowledgeBase(tmp_path) as kb:
        learner = ImitationLearner(Config(), kb, IMAGE)
        first = learner.trial(gesture, "right")
        second = learner.trial(gesture, "right")
    assert first.plan.fit.moved_m >= 0.05 and not second.is_new and second.warm_start
    # Planned there from the start (eq. 6's trajectory is on its targets), not mapped afresh and moved again.
    assert second.plan.fit.moved_m == 0.0, second.plan.fit
    where = [kinematics.forward("right", r.plan.trajectory_rad).mean(axis=0) for r in (first, second)]
    assert np.linalg.norm(where[0] - where[1]) < 0.01, where
