"""Colour reduction (paper Fig. 3 B): a few levels per channel, idempotent, in human search's difference."""
from __future__ import annotations

import numpy as np
import pytest

from common.config.perception import SensingConfig
from common.errors import ConfigError
from evaluation.tracking import iou
from pipeline_run import run_pipeline
from sensing_cpu.colour_reduction import ColourReduction, reduction_lut
from sensing_cpu.human_search import HumanSearch


@pytest.mark.parametrize("levels", [2, 4, 8, 16, 32, 100, 255])
def test_each_channel_takes_exactly_the_given_number_of_levels_and_a_second_pass_changes_nothing(levels):
    img = np.random.default_rng(levels).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    img[0, :, :] = np.arange(160)[:, None] * 255 // 159  # every value present somewhere
    out = ColourReduction(levels)(img)
    assert out.shape == img.shape and out.dtype == np.uint8
    for c in range(3):
        assert len(np.unique(out[..., c])) == levels
    assert np.array_equal(ColourReduction(levels)(out), out)
    # Each value goes to the middle of its bin of equal width: never further than half a bin.
    assert np.abs(out.astype(int) - img).max() <= 256 // levels // 2 + 1
    # Order is kept (a brighter value never reduces to a darker level).
    lut = reduction_lut(levels)
    assert np.all(np.diff(lut.astype(int)) >= 0)


def test_off_is_the_image_itself_and_grey_images_reduce_too():
    img = np.random.default_rng(0).integers(0, 256, (12, 16, 3), dtype=np.uint8)
    for levels in (0, 256):
        assert ColourReduction(levels)(img) is img
    grey = ColourReduction(4)(img[..., 0])
    assert grey.shape == (12, 16) and set(np.unique(grey)) <= {31, 95, 159, 223}


def test_one_level_and_out_of_range_are_refused():
    for bad in (1, -1, 257, 8.0):
        with pytest.raises(ConfigError, match="colour_levels"):
            SensingConfig(colour_levels=bad)


def _flat(value: int) -> np.ndarray:
    return np.full((120, 160, 3), value, np.uint8)


def test_the_difference_is_taken_between_the_reduced_frame_and_the_reduced_memory():
    """70 -> 120 is a change of 50 (> threshold 30), but with 4 levels (bins of 64) both are one colour."""
    frame = _flat(70)
    frame[40:80, 60:100] = 120
    for levels, changed in ((0, True), (4, False), (16, True)):
        search = HumanSearch(SensingConfig(colour_levels=levels))
        search.update(_flat(70))
        search.keep_stages = True
        search.update(frame)
        assert bool(search.foreground[50:70, 70:90].all()) is changed, levels
        assert not search.foreground[:30].any()
        # The stages kept: frame and memory in the same colours (the memory away from the view's border).
        reduced, memory = search.stages["reduced"], search.stages["memory"][10:-10, 10:-10]
        assert len(np.unique(reduced)) == (2 if changed else 1) and len(np.unique(memory)) == 1
        if levels:
            assert set(np.unique(reduced)) | set(np.unique(memory)) <= set(reduction_lut(levels))


def test_without_asking_no_stages_are_kept():
    search = HumanSearch(SensingConfig(colour_levels=8))
    search.update(_flat(70))
    search.update(_flat(70))
    assert search.stages is None


@pytest.mark.parametrize("levels", [0, 8])  # the default, 32, runs in test_human_search.py
def test_person_is_found_on_the_default_scene_with_the_reduction_off_or_coarser(sequence, levels):
    results = run_pipeline(sequence("clean"), colour_levels=levels)
    first = next(i for i, (_, t) in enumerate(results) if t["person_bbox"] is not None)
    later = [(r, t) for r, t in results[first + 30:] if t["person_bbox"] is not None]
    assert len(later) > 500
    ious = np.array([iou(r.human.bbox, t["person_bbox"]) for r, t in later])
    assert np.mean(ious >= 0.5) >= 0.95, np.percentile(ious, [5, 50])
    empty = [r for r, t in results[:first] if t["person_bbox"] is None]
    assert len(empty) > 10 and not any(r.human.detected for r in empty)
    hands = [r for r, t in later if t["glove"] and t["glove"].get("visible")]
    assert np.mean([r.hand.found for r in hands]) >= 0.9
