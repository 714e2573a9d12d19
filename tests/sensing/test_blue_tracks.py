"""Blob identity on synthetic masks: born on the person = glove, born elsewhere = other for life, labels survive a gap."""
from __future__ import annotations

import numpy as np

from evaluation.tracking import disc_mask
from sensing_cpu.blue_tracks import BlueTracks

PERSON = np.zeros((120, 160), np.uint8)
PERSON[10:120, 50:110] = 1  # a body-sized region


def tracks() -> BlueTracks:
    return BlueTracks(min_area_px=4, gate_px=6.0, keep_frames=15)


def on_person(mask: np.ndarray) -> np.ndarray:
    """The person's region as the human search gives it: the body and any blob that touches it."""
    return np.maximum(PERSON, mask)


def test_blob_born_on_the_person_is_the_glove():
    t = tracks()
    blob = disc_mask(80, 50, 6)
    t.update(blob, on_person(blob))
    assert t.glove_track() is not None


def test_blob_from_outside_stays_other_when_it_crosses_the_person():
    t = tracks()
    for u in range(10, 100, 3):  # from the left edge, across the body
        blob = disc_mask(u, 50, 6)
        t.update(blob, on_person(blob) if u >= 50 else PERSON)
    assert t.glove_track() is None
    assert len(t.tracks) == 1 and not t.tracks[0].glove


def test_blob_alone_is_not_a_person_with_a_glove():
    """A blob that is most of the 'person' region (a ball that just started to move) is not born a glove."""
    t = tracks()
    blob = disc_mask(30, 50, 6)
    t.update(blob, blob)
    assert t.glove_track() is None


def test_label_survives_a_short_gap():
    t = tracks()
    for u in range(10, 60, 3):
        t.update(disc_mask(u, 50, 6), PERSON)
    empty = np.zeros_like(PERSON)
    for _ in range(5):  # hidden behind the arm for 5 frames
        t.update(empty, PERSON)
    blob = disc_mask(75, 50, 6)  # it went on moving
    t.update(blob, on_person(blob))
    assert t.glove_track() is None


def test_two_objects_crossing_keep_their_labels():
    """The glove moves right, a ball from outside moves left through it: after they part each keeps its label."""
    t = tracks()
    for k in range(50):
        glove = disc_mask(60 + k, 50, 6)
        other = disc_mask(150 - 1.2 * k, 52, 6)
        mask = np.maximum(glove, other)
        t.update(mask, on_person(glove))
        g = t.glove_track()
        if g is not None and not t.merged(g):
            assert abs(g.u - (60 + k)) < 2.0, (k, g)
    g = t.glove_track()
    assert g is not None and abs(g.u - 109) < 2.0, g
    assert [x.glove for x in t.tracks].count(False) == 1
