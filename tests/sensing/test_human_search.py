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


def _still_room_then(change) -> object:
    """A fixed camera on a textured room for 10 frames, then one frame with ``change(frame)`` painted in."""
    rng = np.random.default_rng(2)
    room = rng.integers(40, 200, (15, 20, 3), dtype=np.uint8).repeat(8, 0).repeat(8, 1)
    search = HumanSearch(SensingConfig(camera_motion="fixed"))
    for _ in range(10):
        assert search.update(room) is None
    frame = room.copy()
    change(frame)
    return search.update(frame)


def test_a_thin_upright_strip_inside_the_view_is_a_misplaced_edge_not_a_person():
    def strip(frame):
        frame[20:100, 70:76] = 255  # 6 x 80 px, away from the image's sides (1/13 as wide as tall)
    assert _still_room_then(strip) is None


def test_a_person_shaped_region_and_a_sliver_at_the_side_are_people():
    def person(frame):
        frame[30:100, 70:90] = 255  # 20 x 70 px
    def sliver(frame):
        frame[20:100, 0:6] = 255    # someone coming in at the left side
    found = _still_room_then(person)
    assert found is not None and found.bbox == [70.0, 30.0, 20.0, 70.0]
    assert _still_room_then(sliver) is not None
