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


def test_a_glove_cut_in_two_by_something_in_front_stays_the_glove():
    """A bar in front of the glove cuts its blob; the piece beyond it, off the body's region, is the glove too."""
    t = tracks()
    beyond_bar = np.arange(160) < 46  # the bar covers u 46..49, just off the body's left edge (u 50)
    for k in range(8):  # the glove moves left on the person
        blob = disc_mask(62 - k, 50, 8)
        t.update(blob, on_person(blob))
    assert t.glove_track() is not None
    for k in range(8, 24):  # behind and past the bar: two pieces, the far one cut off from the body
        blob = disc_mask(62 - k, 50, 8)
        blob[:, 46:50] = 0
        t.update(blob, np.maximum(PERSON, blob * ~beyond_bar))
        assert all(x.glove for x in t.tracks if x.component), (k, t.tracks)
    for k in range(24, 30):  # the bar has gone: the whole glove, beyond where the bar was
        blob = disc_mask(62 - k, 50, 8)
        t.update(blob, np.maximum(PERSON, blob * ~beyond_bar))
        g = t.glove_track()
        assert g is not None and abs(g.u - (62 - k)) < 2.0, (k, t.tracks)


def test_a_second_blob_of_a_glove_s_size_next_to_the_glove_is_not_a_piece_of_it():
    """Within the glove's reach but too big to be a piece of it (with it, more than one glove's area)."""
    t = BlueTracks(min_area_px=4, gate_px=10.0, keep_frames=15)  # reach: the glove's radius + 10 px
    for k in range(10):  # the glove near the body's left edge (u 50)
        glove = disc_mask(60, 50 + k, 8)
        t.update(glove, on_person(glove))
    ball = disc_mask(43, 59, 7)  # appears beside it, 17 px away, mostly off the person's region
    t.update(np.maximum(glove, ball), np.maximum(PERSON, glove))
    labels = sorted((round(x.u), x.glove) for x in t.tracks)
    assert [glove for _, glove in labels] == [False, True], labels
