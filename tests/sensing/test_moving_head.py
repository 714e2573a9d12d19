"""Human search with a moving head: the memory follows a slow pan/tilt, the person stays found during and after it,
a search sweep's fast pans and tilts over an empty room show nobody, and a person who stands for a minute is not
absorbed into the memory."""
from __future__ import annotations

import math

import numpy as np
import pytest

from common.config.perception import SensingConfig
from pipeline_run import run_pipeline
from evaluation.tracking import iou
from sensing_cpu.human_search import HumanSearch

PAN_FROM_S, PAN_TO_S = 4.0, 16.0


def sweep(t_s: float) -> tuple[float, float]:
    """Still, then a slow sweep of +-0.25 rad pan (and +-0.05 rad tilt) over 12 s, then still again."""
    if PAN_FROM_S <= t_s < PAN_TO_S:
        s = t_s - PAN_FROM_S
        return 0.25 * np.sin(2 * np.pi * s / 12.0), 0.05 * np.sin(2 * np.pi * s / 6.0)
    return 0.0, 0.0


def agreement(results, a: int, b: int) -> tuple[float, float, float]:
    """Detected rate, share of frames with person-box IoU >= 0.5, and the median IoU, over frames a..b."""
    seg = [(r, t) for r, t in results[a:b] if t["person_bbox"] is not None]
    assert len(seg) > 0.9 * (b - a)
    ious = np.array([iou(r.human.bbox, t["person_bbox"]) for r, t in seg])
    return float(np.mean([r.human.detected for r, _ in seg])), float(np.mean(ious >= 0.5)), float(np.median(ious))


@pytest.fixture(scope="module")
def panned(sequence):
    return run_pipeline(sequence("pan", 900, head=sweep))


def test_person_found_while_the_head_pans(panned):
    detected, good, median = agreement(panned, int(PAN_FROM_S * 30), int(PAN_TO_S * 30))
    assert detected >= 0.95 and good >= 0.9 and median >= 0.7, (detected, good, median)


def test_person_found_after_the_head_stops(panned):
    detected, good, median = agreement(panned, int(PAN_TO_S * 30) + 30, 900)
    assert detected >= 0.98 and good >= 0.95 and median >= 0.7, (detected, good, median)


def test_glove_tracked_while_the_head_pans(panned):
    """The glove pixel error stays small while the view moves (the foreground is registered)."""
    errors = [np.hypot(r.hand.u - t["glove"]["u"], r.hand.v - t["glove"]["v"])
              for r, t in panned[int(PAN_FROM_S * 30):int(PAN_TO_S * 30)] if t["glove"]["visible"] and r.hand.found]
    visible = sum(t["glove"]["visible"] for _, t in panned[int(PAN_FROM_S * 30):int(PAN_TO_S * 30)])
    assert len(errors) >= 0.9 * visible and np.median(errors) <= 1.5, (len(errors), visible, np.median(errors))


def test_pan_is_followed_not_relearnt(sequence):
    """No relearn during the sweep, and the person's box stays right; a memory that does not follow the view
    sees the room's edges move under the person: far more foreground and a worse box."""
    frames = sequence("pan", 900, head=sweep)

    def run(cfg: SensingConfig) -> tuple[HumanSearch, float, float]:
        search, ious, changed = HumanSearch(cfg), [], []
        for i, (_, img, truth) in enumerate(frames):
            person = search.update(img)
            if PAN_FROM_S * 30 <= i < PAN_TO_S * 30 and truth["person_bbox"] is not None:
                ious.append(0.0 if person is None else iou(person.bbox, truth["person_bbox"]))
                changed.append(float(search.foreground.mean()))
        return search, float(np.median(ious)), float(np.mean(changed))

    search, following_iou, following_fg = run(SensingConfig())
    assert search.relearns == 0
    assert following_iou >= 0.9, following_iou
    _, fixed_iou, fixed_fg = run(SensingConfig(camera_motion="fixed"))
    assert fixed_iou < following_iou - 0.1 and fixed_fg > 1.3 * following_fg, (fixed_iou, fixed_fg, following_fg)


def test_person_standing_a_minute_is_not_absorbed(sequence):
    """60 s in front of the robot (gesturing, body still): the person box still matches at the end."""
    results = run_pipeline(sequence("minute", 1800 + 90))
    detected, good, _ = agreement(results, 1800, 1890)
    assert detected >= 0.98 and good >= 0.95, (detected, good)


def test_view_turn_moves_the_view_over_the_memory():
    """A synthetic 3 px pan of a textured room turns the view ~3 px' worth of azimuth to the left, without a relearn."""
    rng = np.random.default_rng(2)
    room = (rng.random((60, 90, 3)) * 255).astype(np.uint8).repeat(2, 0).repeat(2, 1)
    search = HumanSearch(SensingConfig())
    search.update(room[:, 10:170])
    search.update(room[:, 7:167])   # the content moved 3 px right: the camera turned left
    f_px = 80 / math.tan(math.radians(30))
    assert search.pose[0] == pytest.approx(-3.0 / f_px, abs=0.3 / f_px)
    assert search.pose[1] == pytest.approx(0.0, abs=0.3 / f_px)
    assert search.relearns == 0


DWELLS = [(0.0, 0.0), (0.6, -0.25), (1.2, 0.0), (0.6, -0.25), (0.0, 0.0), (-0.6, -0.25), (-1.2, 0.0), (-0.6, -0.25),
          (0.0, 0.0)]
MOVE_S, DWELL_S = 0.5, 0.7


def search_sweep(t_s: float) -> tuple[float, float]:
    """The search behaviour's sweep: dwell points in pan steps of 0.6 rad, tilt in turn 0 / -0.25 rad, a smooth
    0.5 s move between (peaks near the head's 2 rad/s), then still at the last."""
    leg = MOVE_S + DWELL_S
    k = int(t_s // leg)
    if k >= len(DWELLS) - 1:
        return DWELLS[-1]
    s = min((t_s - k * leg) / MOVE_S, 1.0)
    w = 0.5 - 0.5 * math.cos(math.pi * s)
    (p0, t0), (p1, t1) = DWELLS[k], DWELLS[k + 1]
    return p0 + w * (p1 - p0), t0 + w * (t1 - t0)


@pytest.fixture(scope="module")
def swept(sequence):
    """The sweep over an empty room (~10 s), then still while the person walks in (from 11 s)."""
    return run_pipeline(sequence("search_sweep", 570, head=search_sweep, blur_subframes=2, person_enter_s=11.0))


def test_search_sweep_over_an_empty_room_shows_nobody(swept):
    empty = [r for r, t in swept if t["person_bbox"] is None]
    assert len(empty) > 300
    phantoms = [r.human.frame for r in empty if r.human.detected]
    assert phantoms == [], phantoms


def test_person_found_after_the_sweep(swept):
    later = [(r, t) for r, t in swept[int(13.0 * 30):] if t["person_bbox"] is not None]
    assert len(later) > 60
    ious = np.array([iou(r.human.bbox, t["person_bbox"]) if r.human.detected else 0.0 for r, t in later])
    assert np.mean(ious >= 0.5) >= 0.95, np.percentile(ious, [5, 50])


def test_a_turn_into_the_unseen_leaves_the_memory_s_brightness_alone():
    """A turn the image cannot tell (a bare wall) that brings more unseen than seen into view must not be taken
    for a light switched on: the unseen renders black, and its brightness ratios once turned the memory white."""
    wall = np.full((120, 160, 3), 100, np.uint8)
    search = HumanSearch(SensingConfig())
    for _ in range(6):
        search.update(wall, head=(0.0, 0.0))
    known = search.known > 0
    before = float(search.canvas[known].mean())
    search.update(wall, head=(0.8, 0.0))  # most of this view has never been seen
    assert search.unsure and search.relearns == 0
    assert float(search.canvas[known].mean()) == pytest.approx(before, rel=0.02)
    assert search.person_mask is None
