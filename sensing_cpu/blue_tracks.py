"""Which moving blue blob is the glove: every blob is tracked frame to frame and keeps the label it was born with.

A blob is born a glove only if it is part of the person's foreground region (the glove is on the
end of the arm, and the arm joins the body); one that enters from elsewhere, or apart from the
person, is another object for as long as its track lives, even when it later crosses the person.
A blob that reappears near where a track was lost inherits that track's label (trajectory
continuity), so an object that hides behind the arm for a moment does not come back as a glove.
Something passing in front of the glove can cut its blob in two: a new blob inside where the
glove was, that with the glove's remaining piece makes up no more than the glove's area, is
that cut-off piece and is the glove too (a second object of a glove's size does not fit).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from sensing_cpu.components import components


#: The person's region must be at least this many times the blob's area besides the blob (the arm and body):
#: a hand is a few % of a person, a shirt or a sleeve a third (measured on sim scenes: 1-4 % for the glove).
BODY_TO_BLOB = 9.0
#: A glove track whose blob is larger than that this many frames in a row is another object (a blue shirt
#: its blob grew into as the person came into view, a jacket the glove was taken on).
OVERSIZE_FRAMES = 2
#: A blob born this close (share of the image width) to a blob too large for a hand is a piece of that
#: object (a shirt's sleeve cut off by the forearm across it), not a glove, until it is that far away.
PIECE_GAP = 0.1
#: Once the glove's size is known (``glove_area``), a blob under this share of it is not the glove yet: a
#: highlight on dark clothing, a sliver of something (a glove coming into view grows past it in a frame or two).
SMALL_SHARE = 0.3
#: A glove's blob is a disc: its box at most this long for its width, and at least this full.
COMPACT_ASPECT, COMPACT_FILL = 2.0, 0.55
#: A blob longer than this for its width is a strip (an edge of clothing), never born a glove.
STRIP_ASPECT = 3.0
#: A new blob and the glove's remaining piece together at most this share of the glove's unhidden area: a piece of it.
PIECES_OF_ONE = 1.25


@dataclass
class BlueTrack:
    """One blue blob over time: centre and velocity (px, px/frame), area, label, frames since last seen."""

    ident: int
    u: float
    v: float
    du: float
    dv: float
    area: float
    glove: bool
    age: int = 0
    missed: int = 0
    component: int = 0   # label in this frame's component image (0: not seen this frame)
    peak_area: float = 0.0  # the largest area it showed: its size when nothing hid part of it
    oversize: int = 0  # frames in a row its blob was too large for a hand on the person
    piece: bool = False  # not a glove for now: a piece of a larger blue object (it may become one)
    #: Born beside a blue object too large for a hand (a sleeve cut off by the forearm): it becomes the glove only
    #: once it shows whole, inside the image (a sleeve that runs out of the frame looks hand-sized there).
    beside_big: bool = False

    def predict(self) -> tuple[float, float]:
        k = self.missed + 1
        return self.u + k * self.du, self.v + k * self.dv


class BlueTracks:
    """Nearest-neighbour tracking of the blobs of the moving-blue mask; ``update`` labels this frame's blobs."""

    def __init__(self, min_area_px: int, gate_px: float, keep_frames: int, piece_gap_px: float = 0.0) -> None:
        self.min_area = max(1, int(min_area_px))
        self.gate_px = float(gate_px)
        self.keep_frames = int(keep_frames)
        self.piece_gap_px = float(piece_gap_px)
        self._near_big: np.ndarray | None = None  # distance (px) to the nearest blob too large for a hand
        #: The glove's blob area (px) as last measured alone, set by the hand tracker; None before.
        self.glove_area: float | None = None
        self.tracks: list[BlueTrack] = []
        self.labels: np.ndarray | None = None
        self.stats: np.ndarray | None = None
        self._next = 0

    def reset(self) -> None:
        self.tracks = []

    @staticmethod
    def _components(mask: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """Connected components of a sparse mask, labelled only inside the box around its pixels (cheap)."""
        x, y, w, h = cv2.boundingRect(mask)
        labels = np.zeros(mask.shape, np.int32)
        if w == 0 or h == 0:
            return 1, labels, np.zeros((1, 5), np.int32), np.zeros((1, 2))
        n, roi, stats, cents = components(mask[y:y + h, x:x + w])
        labels[y:y + h, x:x + w] = roi
        stats[:, 0] += x
        stats[:, 1] += y
        cents += (x, y)
        return n, labels, stats, cents

    def _gate(self, t: BlueTrack) -> float:
        """The association radius grows with the track's speed and the time since it was seen."""
        return self.gate_px * (1.0 + 0.5 * t.missed) + np.hypot(t.du, t.dv)

    def update(self, moving_blue: np.ndarray, person: np.ndarray | None) -> list[BlueTrack]:
        """Associate this frame's blobs with the tracks; ``person`` is the person's 0/1 foreground region."""
        n, labels, stats, cents = self._components(moving_blue)
        self.labels, self.stats = labels, stats
        gloves_before = [(t, t.u, t.v) for t in self.tracks if t.glove and t.missed == 0]
        blobs = [i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= self.min_area]
        for t in self.tracks:
            t.component = 0
        pairs = []
        for t in self.tracks:
            pu, pv = t.predict()
            gate = self._gate(t)
            for b in blobs:
                d = float(np.hypot(cents[b, 0] + 0.5 - pu, cents[b, 1] + 0.5 - pv))
                if d <= gate + 0.5 * np.sqrt(stats[b, cv2.CC_STAT_AREA]):
                    pairs.append((d, t.ident, b))
        pairs.sort()
        by_id = {t.ident: t for t in self.tracks}
        taken_t: set[int] = set()
        owners: dict[int, list[BlueTrack]] = {}
        for _, tid, b in pairs:
            # Each track takes its nearest blob; a blob may hold two tracks (two objects merged in the image).
            if tid in taken_t:
                continue
            taken_t.add(tid)
            owners.setdefault(b, []).append(by_id[tid])
        gone: set[int] = set()
        for b, ts in owners.items():
            # Tracks of one label on one blob are one object (pieces of a glove cut by something in front):
            # the oldest goes on.
            for label in (True, False):
                same = sorted((t for t in ts if t.glove == label), key=lambda t: -t.age)
                gone.update(t.ident for t in same[1:])
            ts[:] = [t for t in ts if t.ident not in gone]
        self.tracks = [t for t in self.tracks if t.ident not in gone]
        for b, ts in owners.items():
            cu, cv_ = cents[b, 0] + 0.5, cents[b, 1] + 0.5
            for t in ts:
                t.component = b
                if len(ts) == 1:
                    t.du, t.dv = 0.5 * t.du + 0.5 * (cu - t.u), 0.5 * t.dv + 0.5 * (cv_ - t.v)
                    t.u, t.v, t.area = cu, cv_, float(stats[b, cv2.CC_STAT_AREA])
                    t.peak_area = max(t.peak_area, t.area)
                else:  # merged: each coasts on its own velocity until they part
                    t.u, t.v = t.u + t.du, t.v + t.dv
                t.missed, t.age = 0, t.age + 1
        self._near_big = None
        if person is not None:
            self._demote_oversize(owners, person)
            self._mark_big(blobs, labels, stats, person)
            self._promote_pieces(owners, labels, person)
        for t in self.tracks:
            if t.component == 0:
                t.missed += 1
        self.tracks = [t for t in self.tracks if t.missed <= self.keep_frames]
        lost = [t for t in self.tracks if t.missed > 0]
        for b in blobs:
            if b in owners:
                continue
            self.tracks.append(self._born(b, cents[b] + 0.5, float(stats[b, cv2.CC_STAT_AREA]), labels, person,
                                          lost, gloves_before))
        return self.tracks

    def _hand_limit(self, person: np.ndarray) -> float:
        """The largest blob a hand makes on this person (px)."""
        return cv2.countNonZero(person) / (1.0 + BODY_TO_BLOB)

    def _mark_big(self, blobs: list[int], labels: np.ndarray, stats: np.ndarray, person: np.ndarray) -> None:
        """Where the blobs too large for a hand are, as a distance map (only when there are any)."""
        limit = self._hand_limit(person)
        big = [b for b in blobs if stats[b, cv2.CC_STAT_AREA] > limit]
        if big:
            outside = np.isin(labels, big, invert=True).view(np.uint8)
            self._near_big = cv2.distanceTransform(outside, cv2.DIST_L2, 3)

    def _is_piece(self, b: int, labels: np.ndarray) -> bool:
        """Blob ``b`` lies within ``piece_gap_px`` of a blob too large for a hand (and is not one itself), and is
        not a glove's shape (a disc: a compact, filled box; a sleeve cut off by the forearm is a strip)."""
        if self._near_big is None:
            return False
        if self._compact(b, COMPACT_ASPECT):
            return False
        x, y, w, h = (int(v) for v in self.stats[b, :4])
        inside = labels[y:y + h, x:x + w] == b
        d = self._near_big[y:y + h, x:x + w][inside]
        return bool(d.size and 0 < d.min() <= self.piece_gap_px)

    def _compact(self, b: int, aspect: float) -> bool:
        """Blob ``b``'s box is at most ``aspect`` times as long as it is wide and ``COMPACT_FILL`` full."""
        w, h, area = (int(v) for v in self.stats[b, 2:5])
        return max(w, h) <= aspect * min(w, h) and area >= COMPACT_FILL * w * h

    def _too_small(self, b: int) -> bool:
        """Blob ``b`` is well under the glove's known size, or a strip no glove makes (even blurred or half hidden)."""
        if not self._compact(b, STRIP_ASPECT):
            return True
        return self.glove_area is not None and self.stats[b, cv2.CC_STAT_AREA] < SMALL_SHARE * self.glove_area

    def _promote_pieces(self, owners: dict[int, list[BlueTrack]], labels: np.ndarray, person: np.ndarray) -> None:
        """A piece alone on a blob that is now away from the large object, hand-sized, a disc's shape and on the
        person: the glove. One born beside a large object must also show whole (touch no side of the image)."""
        for b, ts in owners.items():
            t = ts[0] if len(ts) == 1 else None
            if t is not None and t.piece and (not t.beside_big or self._whole_in_view(b, labels)) \
                    and not self._is_piece(b, labels) and not self._too_small(b) and self._compact(b, COMPACT_ASPECT) \
                    and self._on_person(b, labels, person):
                t.piece, t.glove, t.oversize = False, True, 0

    def _whole_in_view(self, b: int, labels: np.ndarray) -> bool:
        """Blob ``b`` touches no side of the image: its size and shape are its own, not where the frame cuts it."""
        x, y, w, h = (int(v) for v in self.stats[b, :4])
        return x > 0 and y > 0 and x + w < labels.shape[1] and y + h < labels.shape[0]

    def _demote_oversize(self, owners: dict[int, list[BlueTrack]], person: np.ndarray) -> None:
        """A glove track on a blob too large for a hand on this person, ``OVERSIZE_FRAMES`` in a row, is not the glove."""
        limit = self._hand_limit(person)
        for b, ts in owners.items():
            big = self.stats[b, cv2.CC_STAT_AREA] > limit  # alone or merged with another object in it
            for t in ts:
                if not t.glove:
                    continue
                t.oversize = t.oversize + 1 if big else 0
                if t.oversize >= OVERSIZE_FRAMES:
                    t.glove, t.piece = False, True

    def _cut_off_glove(self, centre: np.ndarray, area: float, gloves_before: list) -> bool:
        """The new blob lies within a glove's size of where a glove track was last frame, and it and that
        track's piece now make at most one glove (its size unhidden)."""
        for t, u, v in gloves_before:
            if t.component == 0 or t not in self.tracks:
                continue
            reach = np.sqrt(t.peak_area / np.pi) + self.gate_px
            if (np.hypot(centre[0] - u, centre[1] - v) <= reach
                    and area + float(self.stats[t.component, cv2.CC_STAT_AREA]) <= PIECES_OF_ONE * t.peak_area):
                return True
        return False

    def _born(self, b: int, centre: np.ndarray, area: float, labels: np.ndarray,
              person: np.ndarray | None, lost: list[BlueTrack], gloves_before: list) -> BlueTrack:
        """A new blob: the label of a lost track it could be, else glove if it is a piece cut off the glove
        or lies on the person."""
        glove = None
        best = np.inf
        for t in lost:
            pu, pv = t.predict()
            d = float(np.hypot(centre[0] - pu, centre[1] - pv))
            if d <= self._gate(t) + 0.5 * np.sqrt(area) and d < best:
                best, glove = d, t.glove
        piece = beside_big = False
        if glove is None and self._cut_off_glove(centre, area, gloves_before):
            glove = True  # a piece of the glove, whatever its shape
        elif glove is None:
            glove = bool(person is not None and self._on_person(b, labels, person))
            if glove:
                beside_big = self._is_piece(b, labels)
                if beside_big or self._too_small(b):
                    glove, piece = False, True
        self._next += 1
        return BlueTrack(self._next, float(centre[0]), float(centre[1]), 0.0, 0.0, area, glove, component=b,
                         peak_area=area, piece=piece, beside_big=beside_big)

    def _on_person(self, b: int, labels: np.ndarray, person: np.ndarray) -> bool:
        """Most of the blob lies in the person's region, and that region is mostly not the blob: a body is attached."""
        x, y, w, h = (int(s) for s in self.stats[b, :4])
        inside = labels[y:y + h, x:x + w] == b
        area = np.count_nonzero(inside)
        on = np.count_nonzero(person[y:y + h, x:x + w][inside])
        return bool(on >= 0.5 * area and cv2.countNonZero(person) - on >= BODY_TO_BLOB * area)

    def sharing(self, track: BlueTrack) -> list[BlueTrack]:
        """The other tracks that hold the same blob this frame (objects overlapping in the image)."""
        return [t for t in self.tracks if t is not track and t.component and t.component == track.component]

    def merged(self, track: BlueTrack) -> bool:
        return bool(self.sharing(track))

    @staticmethod
    def correct(track: BlueTrack, u: float, v: float) -> None:
        """Move a track to where the template matcher found its object (the only way through a merge)."""
        track.du, track.dv = 0.5 * track.du + 0.5 * (u - track.u + track.du), 0.5 * track.dv + 0.5 * (v - track.v + track.dv)
        track.u, track.v = u, v

    def glove_track(self) -> BlueTrack | None:
        """The oldest glove-labelled track seen in this frame, if any."""
        seen = [t for t in self.tracks if t.glove and t.component]
        return max(seen, key=lambda t: t.age) if seen else None

    def other_components(self) -> list[int]:
        """Components held only by non-glove tracks this frame (merged ones are kept)."""
        glove_c = {t.component for t in self.tracks if t.glove and t.component}
        return sorted({t.component for t in self.tracks if not t.glove and t.component} - glove_c)
