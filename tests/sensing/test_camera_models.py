"""The camera motion models (``sensing.camera_motion``) on the scenes made for them (``sim/scenes.py``).

``fixed``: nothing moves the view, so a person walking in, walking about, a second person, a light drop, a
thrown ball or a person leaving is never a view turn, and the glove is found as on a still head. ``image``:
the view is followed from the image alone (a hand-held camera, no head pose), and one region moving over a
still background is a person, not a turn. ``head`` (head poses, image refinement) is in test_moving_head.py.

Today (before the models: ``sensing.follow_view=true`` without head poses is image following, ``false`` is
close to ``fixed``), glove found on visible frames / frames with a view turn:

    scene               follow_view=true (image)      follow_view=false
    fixed_walk_in       0.00, 119 turned (115 px)     1.00, 0 turned
    fixed_walk_across   0.00, 224 turned (102 px)     1.00, 0
    fixed_two_people    0.00, 209 turned (107 px)     1.00, 0
    fixed_light_drop    0.00, 122 turned              0.63 (a relearn at the drop takes the person in)
    fixed_blue_ball     1.00, 27 turned (64 px)       1.00, 0
    fixed_leave         0.00, 113 turned (149 px)     1.00, 0
    fixed_there_at_start (added with the ghost check; before it: docs/benchmarks.md, "Camera motion models")
    hand_held           0.32 (view followed to 3.1 px) 0.91, person box right on 25 % of frames
"""
from __future__ import annotations

import numpy as np
import pytest

from camera_runs import brief, score
from sim.scenes import scene

#: Focal length of the sim's head camera (60 deg across 160 px), to give view turns in pixels.
FOCAL_PX = 80 / np.tan(np.radians(30))
FIXED_SCENES = ["fixed_walk_in", "fixed_walk_across", "fixed_two_people", "fixed_light_drop", "fixed_blue_ball",
                "fixed_leave", "fixed_there_at_start"]


def turns_px(steps) -> np.ndarray:
    """Each frame's view turn (azimuth, elevation) in pixels."""
    return np.array([s.view_turn for s in steps]) * FOCAL_PX


@pytest.mark.parametrize("name", FIXED_SCENES)
def test_a_fixed_camera_finds_the_glove_and_the_person(scene_run, name):
    """Found >= 98 % of visible frames within 1.5 px (median), no false glove, the person's box right (IoU >= 0.5)
    on 90 % of the frames after the walk-in. Today only follow_view=false passes, and not on the light drop."""
    s = score(scene_run(name, camera_motion="fixed"), scene(name).settled_from)
    assert s["visible_frames"] >= 100, brief(s)
    assert s["found_rate"] >= 0.98 and s["median_px"] <= 1.5, brief(s)
    assert s["false_glove_rate"] <= 0.01, brief(s)
    assert s["person_iou_ok"] >= 0.9, brief(s)


@pytest.mark.parametrize("name", FIXED_SCENES)
def test_a_fixed_camera_never_turns(scene_run, name):
    """``HumanSearch.view_turn`` is (0, 0) on every frame. Today's image following turns on every one of these."""
    turned = [s.truth["frame"] for s in scene_run(name, camera_motion="fixed") if s.view_turn != (0.0, 0.0)]
    assert turned == [], f"{len(turned)} frames turned, first {turned[:10]}"


def test_after_the_person_leaves_nobody_and_no_glove(scene_run):
    """Once the person is out of the view (the last ~2 s) the room is empty: no person, no glove, on every frame."""
    steps = scene_run("fixed_leave", camera_motion="fixed")
    present = [s.truth["frame"] for s in steps if s.truth["person_bbox"] is not None]
    after = [s for s in steps if s.truth["frame"] > present[-1]]
    assert len(after) >= 45, len(after)
    assert [s.truth["frame"] for s in after if s.result.human.detected or s.result.hand.found] == []


def test_image_following_takes_a_person_walking_in_for_a_person(scene_run):
    """On the fixed walk-in the image model sees one region move over a still room: no turn above 0.5 px in any
    frame, less than 1 px in all, and the glove is found. Today: 46 frames turn by more than 0.5 px (up to
    6.2 px), 115 px in all, and the glove is found on 0 of 169 visible frames (the issue's 0 of 338)."""
    steps = scene_run("fixed_walk_in", camera_motion="image")
    turns = turns_px(steps)
    big = [s.truth["frame"] for s, t in zip(steps, turns) if np.hypot(*t) > 0.5]
    assert big == [], f"{len(big)} frames turned > 0.5 px, first {big[:10]}"
    assert np.hypot(*turns.sum(axis=0)) < 1.0, turns.sum(axis=0)
    s = score(steps, scene("fixed_walk_in").settled_from)
    assert s["found_rate"] >= 0.98 and s["median_px"] <= 1.5 and s["person_iou_ok"] >= 0.9, brief(s)


def test_image_following_follows_a_hand_held_camera(scene_run):
    """A hand-held pan of +-0.25 rad with a shake, no head pose: the summed view turns follow the camera's azimuth
    (median error <= 1 px, at most 4 px), and glove and person are found, no false glove (a road sign is in view).
    Today the view is followed (3.1 px at most) but the glove is found on 32 % of visible frames."""
    steps = scene_run("hand_held", camera_motion="image")
    assert all(s.truth["head"] is not None for s in steps)
    azimuth = np.cumsum(turns_px(steps)[:, 0])
    truth = np.array([-(s.truth["head"][0] - steps[0].truth["head"][0]) for s in steps]) * FOCAL_PX
    error = np.abs(azimuth - truth)
    assert np.ptp(truth) > 60  # the scene pans far enough to matter
    assert np.median(error) <= 1.0 and error.max() <= 4.0, (np.median(error), error.max(), int(np.argmax(error)))
    s = score(steps, scene("hand_held").settled_from)
    assert s["found_rate"] >= 0.98 and s["median_px"] <= 1.5, brief(s)
    assert s["false_glove_rate"] <= 0.01 and s["person_iou_ok"] >= 0.9, brief(s)
