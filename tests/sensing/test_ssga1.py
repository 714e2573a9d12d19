"""SSGA-1 on synthetic masks: finds a disc, prefers the right size, is seeded, stays silent on nothing."""
from __future__ import annotations

import cv2
import numpy as np

from common.config.perception import SensingConfig, Ssga1Config
from sensing_cpu.glove_hsv import GloveMask
from sensing_cpu.hand_tracker import HandTracker
from sensing_cpu.human_search import Person
from sensing_cpu.ssga1 import Ssga1, template_fitness


def disc_mask(u, v, r, shape=(120, 160)):
    m = np.zeros(shape, np.uint8)
    cv2.circle(m, (u, v), r, 1, -1)
    return m


def test_fitness_peaks_at_the_disc_centre_and_size():
    m = disc_mask(80, 60, 8)
    ii = GloveMask.integral(m)
    cands = np.array([[80.5, 60.5, 7.0], [84.5, 60.5, 7.0], [80.5, 60.5, 2.0], [80.5, 60.5, 14.0], [30.5, 30.5, 7.0]])
    f = template_fitness(ii, cands)
    assert int(np.argmax(f)) == 0
    assert f[4] <= 0.0


def test_search_finds_disc_and_is_deterministic():
    m = disc_mask(100, 40, 7)
    ii = GloveMask.integral(m)
    out = []
    for _ in range(2):
        ga = Ssga1(Ssga1Config(seed=3), 1.6, 20.0)
        match = ga.search(m, ii, (0, 0, 160, 120))
        out.append((match.u, match.v, match.evaluations))
    assert out[0] == out[1]
    assert abs(out[0][0] - 100.5) < 0.6 and abs(out[0][1] - 40.5) < 0.6
    assert out[0][2] == 300


def test_population_is_carried_between_frames():
    ga = Ssga1(Ssga1Config(), 1.6, 20.0)
    for u in range(60, 90, 3):  # a glove moving 3 px per frame
        m = disc_mask(u, 50, 7)
        match = ga.search(m, GloveMask.integral(m), (0, 0, 160, 120))
        assert abs(match.u - (u + 0.5)) < 0.6
    assert ga.pop is not None and len(ga.pop) == 120


def test_no_glove_colour_means_found_false():
    tracker = HandTracker(SensingConfig(), Ssga1Config(), 160, 120)
    grey = np.full((120, 160, 3), 128, np.uint8)
    res = tracker.track(grey, Person([40, 0, 80, 120], [80, 60], 5000), None)
    assert not res.found and res.u is None


def test_blue_outside_the_person_region_is_ignored():
    img = np.full((120, 160, 3), 128, np.uint8)
    cv2.circle(img, (145, 60), 8, (25, 50, 230), -1)  # RGB blue, far right
    tracker = HandTracker(SensingConfig(glove_needs_motion=False), Ssga1Config(), 160, 120)
    assert not tracker.track(img, Person([20, 0, 60, 120], [50, 60], 5000)).found
    # A blob first seen apart from the person stays "another object" for as long as it is tracked ...
    assert not tracker.track(img, Person([110, 0, 45, 120], [130, 60], 5000)).found
    # ... while one first seen on the person is the glove.
    fresh = HandTracker(SensingConfig(glove_needs_motion=False), Ssga1Config(), 160, 120)
    assert fresh.track(img, Person([110, 0, 45, 120], [130, 60], 5000)).found
