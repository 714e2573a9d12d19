"""Human search by differential extraction against the person's true box in the sim."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline_run import run_pipeline
from evaluation.tracking import iou
from sensing_cpu.human_search import HumanSearch
from common.config.perception import SensingConfig


def in_view_for_1s(results, rate_hz=30.0):
    """Results from 1 s after the person first appears in the image."""
    first = next(i for i, (_, t) in enumerate(results) if t["person_bbox"] is not None)
    return [(r, t) for r, t in results[first + int(rate_hz):] if t["person_bbox"] is not None]


@pytest.mark.parametrize("variant,options", [("clean", {}), ("distractor", {"distractor": True})])
def test_person_box_overlaps_truth(sequence, variant, options):
    later = in_view_for_1s(run_pipeline(sequence(variant, **options)))
    assert len(later) > 500
    ious = np.array([iou(r.human.bbox, t["person_bbox"]) for r, t in later])
    assert np.mean(ious >= 0.5) >= 0.95, np.percentile(ious, [5, 50])


def test_empty_room_has_no_person(sequence):
    frames = sequence("clean")
    results = run_pipeline(frames[:40])
    empty = [r for r, t in results if t["person_bbox"] is None]
    assert len(empty) > 10
    assert not any(r.human.detected for r in empty)


def test_whole_view_change_relearns_background():
    """A panned head changes every pixel: the memory starts over instead of reporting one huge person."""
    rng = np.random.default_rng(1)
    search = HumanSearch(SensingConfig())
    # Two unrelated rooms: patches of 8 px (the memory tolerates a pixel of resampling, not a new view).
    a = rng.integers(0, 255, (15, 20, 3), dtype=np.uint8).repeat(8, 0).repeat(8, 1)
    b = rng.integers(0, 255, (15, 20, 3), dtype=np.uint8).repeat(8, 0).repeat(8, 1)
    assert search.update(a) is None
    assert search.update(b) is None
    assert search.relearns == 1
    assert search.update(b) is None  # b is the new memory: nothing moves
