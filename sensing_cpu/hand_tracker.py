"""Glove tracking: HSV mask, the glove's blob among the moving blue ones, then SSGA-1 around it in the person's region.

found=false is never a guess: no prediction, no hold.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from common.config.perception import SensingConfig, Ssga1Config
from sensing_cpu.blue_tracks import BODY_TO_BLOB, PIECE_GAP, BlueTracks
from sensing_cpu.glove_hsv import GloveMask
from sensing_cpu.human_search import Person
from sensing_cpu.ssga1 import Match, Ssga1
from sensing_cpu.two_blues import drop_darker_blue

#: A match this good, alone on its blob, teaches the colour mask the glove's own saturation and value.
LEARN_SCORE = 0.6
#: ... and its blob's area moves the glove's known size this share of the way.
AREA_RATE = 0.2
REFERENCE_AREA_PX = 160 * 120
REFERENCE_WIDTH_PX = 160
MOVING_FRACTION = 0.7  # found_min_pixels is given for the paper's 160x120 image


@dataclass
class HandResult:
    found: bool
    u: float | None
    v: float | None
    score: float
    match: Match | None
    region: tuple[int, int, int, int] | None


class HandTracker:
    """Finds the glove centre in one frame; carries the SSGA-1 population and the blob tracks to the next."""

    def __init__(self, cfg: SensingConfig, ga: Ssga1Config, width: int, height: int) -> None:
        self.cfg = cfg
        self.width, self.height = width, height
        self.colour = GloveMask(cfg)
        self.ga = Ssga1(ga, max(1.0, cfg.glove_radius_min * width), max(1.5, cfg.glove_radius_max * width))
        scale_area = width * height / REFERENCE_AREA_PX
        self.min_pixels = max(1, int(round(cfg.found_min_pixels * scale_area)))
        self.blobs = BlueTracks(int(round(cfg.track_min_pixels * scale_area)),
                                cfg.track_gate_px * width / REFERENCE_WIDTH_PX, cfg.track_keep_frames,
                                piece_gap_px=PIECE_GAP * width)
        self.mask: np.ndarray | None = None
        self._dropped: np.ndarray | None = None
        self._merged = None  # the glove's track when it shares its blob with another object
        self._kernel = np.ones((3, 3), np.uint8)

    def region(self, person: Person | None) -> tuple[int, int, int, int] | None:
        """The person's box grown by ``person_margin`` (the whole image without a person, if allowed)."""
        if person is None:
            return None if self.cfg.hand_requires_person else (0, 0, self.width, self.height)
        x, y, w, h = person.bbox
        mx, my = self.cfg.person_margin * w, self.cfg.person_margin * h
        x0, y0 = max(int(x - mx), 0), max(int(y - my), 0)
        x1, y1 = min(int(np.ceil(x + w + mx)), self.width), min(int(np.ceil(y + h + my)), self.height)
        return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None

    @property
    def refine_scale(self) -> float:
        """The centroid window's size in template half-sides: inside the template while the glove shares its blob."""
        return 1.0 if self._merged is not None else 1.3

    def _mostly_moving(self, colour: np.ndarray, match: Match) -> bool:
        """Most blue pixels at the match must be foreground: a distractor half-uncovered by the person is not."""
        half = 1.3 * match.r + 1.0
        x0, y0 = max(int(match.u - half), 0), max(int(match.v - half), 0)
        x1, y1 = int(np.ceil(match.u + half)), int(np.ceil(match.v + half))
        raw = cv2.countNonZero(colour[y0:y1, x0:x1])
        return raw > 0 and match.pixels >= MOVING_FRACTION * raw

    def _glove_window(self, region: tuple[int, int, int, int] | None,
                      person_mask: np.ndarray | None) -> tuple[int, int, int, int] | None:
        """Track the blue blobs; drop the other objects' pixels from the mask; the window around the glove's blob."""
        if person_mask is not None and self.colour.hsv is not None:
            split = self.mask.copy()
            if drop_darker_blue(split, self.colour.hsv[..., 2], cv2.countNonZero(person_mask) / (1.0 + BODY_TO_BLOB)):
                self.mask = split
        self.blobs.update(self.mask, person_mask)
        self._dropped, self._merged = None, None
        glove = self.blobs.glove_track()
        if glove is None or region is None:
            return None
        others = self.blobs.other_components()
        if others:
            drop = np.zeros(len(self.blobs.stats), np.uint8)
            drop[others] = 1
            self._dropped = drop[self.blobs.labels]
            self.mask = self.mask * (1 - self._dropped)
        self._merged = glove if self.blobs.merged(glove) else None
        if self._merged is None:
            x, y, w, h = (int(s) for s in self.blobs.stats[glove.component, :4])
            m = self.blobs.gate_px + self.ga.r_max * 0.5
        else:
            # Two objects in one blob: split its pixels between them by which one's track is nearer
            # (the bisector of two discs of a size), then search around where the glove's track says it is.
            self.mask = self.mask.copy()
            self._split(glove)
            half = np.sqrt(glove.area / np.pi) + self.blobs.gate_px
            x, y, w, h, m = glove.u - half, glove.v - half, 2 * half, 2 * half, 0.0
        x0, y0 = max(int(x - m), region[0]), max(int(y - m), region[1])
        x1, y1 = min(int(np.ceil(x + w + m)), region[2]), min(int(np.ceil(y + h + m)), region[3])
        return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None

    def _split(self, glove) -> None:
        """Clear the merged blob's pixels that lie nearer another object's track than the glove's."""
        x, y, w, h = (int(v) for v in self.blobs.stats[glove.component, :4])
        cols = np.arange(x, x + w) + 0.5
        rows = (np.arange(y, y + h) + 0.5)[:, None]
        mine = (cols - glove.u) ** 2 + (rows - glove.v) ** 2
        theirs = np.full_like(mine, np.inf)
        for t in self.blobs.sharing(glove):
            np.minimum(theirs, (cols - t.u) ** 2 + (rows - t.v) ** 2, out=theirs)
        blob = self.blobs.labels[y:y + h, x:x + w] == glove.component
        self.mask[y:y + h, x:x + w][blob & (theirs < mine)] = 0

    def track(self, rgb: np.ndarray, person: Person | None, foreground: np.ndarray | None = None,
              person_mask: np.ndarray | None = None) -> HandResult:
        """Colour mask (kept to the moving foreground when asked), the glove's blob, then SSGA-1 around it."""
        self.mask = self.colour.mask(rgb)
        colour = self.mask
        if self.cfg.glove_needs_motion and foreground is not None:
            self.mask = colour.copy()
            # Blue scenery is in the long-term memory, so it is not foreground: a static distractor drops out,
            # and so does the blue wall beside a moving arm (the foreground is not grown into it).
            cv2.bitwise_and(self.mask, foreground, dst=self.mask)
        region = self.region(person)
        if self.cfg.glove_identity:
            # Every frame, person or not, so an object is labelled before it reaches the person.
            if person is None:
                person_mask = None
            if person_mask is None and region is not None:  # no foreground region given: the search box
                person_mask = np.zeros((self.height, self.width), np.uint8)
                person_mask[region[1]:region[3], region[0]:region[2]] = 1
            moving = self.mask
            region = self._glove_window(region, person_mask)
            if self.mask is not moving:  # the other objects' moving pixels left out; static blue stays in
                colour = colour - cv2.subtract(moving, self.mask)
        if region is None:
            self.ga.reset()
            self.colour.learn(None)
            return HandResult(False, None, None, 0.0, None, None)
        ii = GloveMask.integral(self.mask)
        # In a merged blob the centroid window stays inside the template, so the other object's pixels stay out.
        match = self.ga.search(self.mask, ii, region, refine_scale=self.refine_scale)
        if self._merged is not None and match is not None and match.pixels >= self.min_pixels:
            self.blobs.correct(self._merged, match.u, match.v)
        if match is not None and colour is not self.mask and not self._mostly_moving(colour, match):
            self.colour.learn(None)
            return HandResult(False, None, None, match.score, match, region)
        if match is None or match.score < self.cfg.found_score or match.pixels < self.min_pixels:
            self.colour.learn(None)
            return HandResult(False, None, None, match.score if match else 0.0, match, region)
        self._learn_colour(match)
        return HandResult(True, match.u, match.v, match.score, match, region)

    def _learn_colour(self, match: Match) -> None:
        """The glove's pixels in its window teach the colour mask, when the glove is alone and matched well."""
        if self._merged is not None or match.score < LEARN_SCORE:
            return
        half = match.r + 1.0
        x0, y0 = max(int(match.u - half), 0), max(int(match.v - half), 0)
        x1, y1 = int(np.ceil(match.u + half)), int(np.ceil(match.v + half))
        self.colour.learn(self.mask[y0:y1, x0:x1], (x0, y0, x1, y1))
        glove = self.blobs.glove_track()
        if glove is not None and not self.blobs.merged(glove):
            known = self.blobs.glove_area
            self.blobs.glove_area = glove.area if known is None else known + AREA_RATE * (glove.area - known)
