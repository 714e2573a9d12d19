"""Glove tracking (HSV + SSGA-1) on sim frames against the sim's ground truth (issue 3 "Must show")."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline_run import run_pipeline
from evaluation.tracking import GloveScore
from sim.world import VISIBLE_FRACTION

VARIANTS = {
    "clean": {},
    "distractor": {"distractor": True},
    "darker_30": {"brightness": lambda i: 0.7},
    "brighter_30": {"brightness": lambda i: 1.3},
    # The light switches during the sequence, both ways.
    "light_steps": {"distractor": True, "brightness": lambda i: 1.0 if i < 300 else (0.7 if i < 600 else 1.3)},
}


def score(results) -> dict:
    s = GloveScore()
    for r, truth in results:
        s.add(r.hand.found, r.hand.u, r.hand.v, truth["glove"])
    return s.summary()


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_glove_accuracy_and_silence(sequence, variant):
    results = run_pipeline(sequence(variant, **VARIANTS[variant]))
    summary = score(results)
    assert summary["visible_frames"] > 300 and summary["hidden_frames"] > 100, summary
    assert summary["median_px"] <= 1.5, summary
    assert summary["p95_px"] <= 3.0, summary
    assert summary["found_rate"] >= 0.98, summary
    assert summary["silent_rate"] >= 0.99, summary


def test_hidden_glove_reports_no_position(sequence):
    """found=false carries no u, v: the tracker does not invent a position."""
    results = run_pipeline(sequence("distractor", distractor=True))
    hidden = [r for r, t in results if not t["glove"]["visible"]]
    assert hidden
    assert all(r.hand.u is None and r.hand.v is None for r in hidden if not r.hand.found)


def test_half_occluded_glove_recovers_within_3_frames(sequence):
    """A plate covers half the glove for 6 frames in each of 3 gestures; afterwards the error is back <= 3 px."""
    windows = [(130, 136), (200, 206), (420, 426)]
    frames = sequence("occluded", 450, occlude=lambda i: any(a <= i < b for a, b in windows))
    results = run_pipeline(frames)
    for a, b in windows:
        during = [t["glove"]["fraction"] for _, t in results[a:b]]
        assert 0.25 <= np.median(during) <= VISIBLE_FRACTION + 0.2, during  # really about half hidden
        before = results[a - 1]
        assert before[1]["glove"]["visible"] and before[0].hand.found
        recovered = []
        for r, t in results[b:b + 3]:
            g = t["glove"]
            recovered.append(r.hand.found and np.hypot(r.hand.u - g["u"], r.hand.v - g["v"]) <= 3.0)
        assert any(recovered), (a, b, [(r.hand, t["glove"]) for r, t in results[b:b + 3]])
        # And it stays recovered.
        for r, t in results[b + 3:b + 10]:
            g = t["glove"]
            if g["visible"]:
                assert r.hand.found and np.hypot(r.hand.u - g["u"], r.hand.v - g["v"]) <= 3.0


def test_plain_colour_centroid_is_fooled_by_the_distractor(sequence):
    """The reason for the person region and the template: a whole-image blob centroid picks the blue ball."""
    from evaluation.baseline_tracker import BlobCentroid

    frames = sequence("distractor", distractor=True)
    base, s = BlobCentroid(), GloveScore()
    for i, img, truth in frames:
        found, u, v = base.track(img)
        s.add(found, u, v, truth["glove"])
    summary = s.summary()
    assert summary["silent_rate"] < 0.5 or summary["p95_px"] > 3.0, summary
