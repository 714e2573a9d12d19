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


def _box(mask: np.ndarray, y0: int, y1: int, x0: int, x1: int) -> np.ndarray:
    out = mask.copy()
    out[y0:y1, x0:x1] = 1
    return out


def test_a_strip_of_clothing_becomes_the_glove_only_in_a_disc_s_shape():
    """A sleeve's edge on the person (a strip: a piece) that widens to a box 3x as long as wide stays a piece;
    only a hand's shape (at most 2x as long as wide) is the glove (the navy sleeve while the head panned)."""
    t = tracks()
    empty = np.zeros_like(PERSON)
    for _ in range(3):
        strip = _box(empty, 40, 64, 70, 77)  # 7 x 24 px
        t.update(strip, on_person(strip))
    assert t.glove_track() is None and t.tracks[0].piece
    for _ in range(5):
        strip = _box(empty, 40, 64, 70, 78)  # 8 x 24 px: exactly 3x, not a strip any more, not a disc either
        t.update(strip, on_person(strip))
        assert t.glove_track() is None, "a box 3x as long as wide was taken for the glove"
    hand = _box(empty, 42, 60, 68, 80)  # 12 x 18 px
    t.update(hand, on_person(hand))
    assert t.glove_track() is not None and t.glove_track().ident == t.tracks[0].ident


def test_a_piece_born_beside_a_shirt_is_the_glove_only_once_it_shows_whole_in_the_image():
    """A piece of sleeve born beside the shirt's blob, that moves away from it along the image's top edge in a
    hand's shape, is cut there by the frame: not the glove until it lies whole inside the image."""
    t = BlueTracks(min_area_px=4, gate_px=6.0, keep_frames=15, piece_gap_px=16.0)
    shirt = _box(np.zeros_like(PERSON), 10, 80, 60, 100)  # too large for a hand on this person
    pieces = [(0, 6, x0, x0 + 20) for x0 in (38, 35)]             # a 20 x 6 strip near the shirt
    pieces += [(0, 14, x0, x0 + 20) for x0 in range(32, -1, -3)]  # a hand's box at the top edge, away from it
    for y0, y1, x0, x1 in pieces:
        mask = _box(shirt, y0, y1, x0, x1)
        t.update(mask, on_person(mask))
        g = t.glove_track()
        assert g is None, f"the piece at the image's top edge (box x {x0}..{x1}) was taken for the glove"
    for y0 in range(3, 30, 3):  # down into the image, whole
        mask = _box(shirt, y0, y0 + 14, 2, 22)
        t.update(mask, on_person(mask))
    g = t.glove_track()
    assert g is not None and abs(g.u - 12.0) < 1.0, [(x.u, x.v, x.glove, x.piece) for x in t.tracks]
