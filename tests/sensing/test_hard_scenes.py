"""Tracking when the scene fights back: a second blue object in motion, a fast blurred hand, a bar in front of the glove."""
from __future__ import annotations

import pytest

from pipeline_run import run_pipeline
from evaluation.tracking import GloveScore

SCENES = {
    "blue_object": {"blue_object": True},
    "passer": {"passer": True},
    "fast_blur": {"blur_subframes": 5, "gesture_duration_s": 1.2},
}


def score(results) -> dict:
    s = GloveScore()
    for r, truth in results:
        s.add(r.hand.found, r.hand.u, r.hand.v, truth["glove"], truth.get("blue_object"))
    return s.summary()


@pytest.mark.parametrize("scene", list(SCENES))
def test_glove_in_hard_scenes(sequence, scene):
    summary = score(run_pipeline(sequence(scene, **SCENES[scene])))
    assert summary["visible_frames"] > 300 and summary["absent_frames"] > 100, summary
    assert summary["median_px"] <= 1.5, summary
    assert summary["p95_px"] <= 4.0, summary
    assert summary["found_rate"] >= 0.95, summary
    assert summary["false_rate"] <= 0.02, summary


def test_moving_blue_object_is_never_the_glove(sequence):
    """With the glove out of sight and the blue ball in view (often over the person), nothing is reported."""
    summary = score(run_pipeline(sequence("blue_object", **SCENES["blue_object"])))
    assert summary["absent_other_in_view_frames"] > 100, summary
    assert summary["false_rate_other_in_view"] <= 0.02, summary


def test_without_identity_the_blue_object_is_taken_for_the_glove(sequence):
    """The reason for the blob tracks: the person region and SSGA-1 alone report the ball."""
    summary = score(run_pipeline(sequence("blue_object", **SCENES["blue_object"]), glove_identity="false"))
    assert summary["false_rate_other_in_view"] > 0.2, summary
