"""Glove tracking: HSV mask, then SSGA-1 inside and near the person's region; found=false is never a guess."""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from common.config.perception import SensingConfig, Ssga1Config
from sensing_cpu.glove_hsv import GloveMask
from sensing_cpu.human_search import Person
from sensing_cpu.ssga1 import Match, Ssga1

REFERENCE_AREA_PX = 160 * 120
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
    """Finds the glove centre in one frame; carries the SSGA-1 population to the next."""

    def __init__(self, cfg: SensingConfig, ga: Ssga1Config, width: int, height: int) -> None:
        self.cfg = cfg
        self.width, self.height = width, height
        self.colour = GloveMask(cfg)
        self.ga = Ssga1(ga, max(1.0, cfg.glove_radius_min * width), max(1.5, cfg.glove_radius_max * width))
        self.min_pixels = max(1, int(round(cfg.found_min_pixels * width * height / REFERENCE_AREA_PX)))
        self.mask: np.ndarray | None = None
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

    def _mostly_moving(self, colour: np.ndarray, match: Match) -> bool:
        """Most blue pixels at the match must be foreground: a distractor half-uncovered by the person is not."""
        half = 1.3 * match.r + 1.0
        x0, y0 = max(int(match.u - half), 0), max(int(match.v - half), 0)
        x1, y1 = int(np.ceil(match.u + half)), int(np.ceil(match.v + half))
        raw = cv2.countNonZero(colour[y0:y1, x0:x1])
        return raw > 0 and match.pixels >= MOVING_FRACTION * raw

    def track(self, rgb: np.ndarray, person: Person | None, foreground: np.ndarray | None = None) -> HandResult:
        """Colour mask (kept to the moving foreground when asked), then SSGA-1 in the person's region."""
        self.mask = self.colour.mask(rgb)
        colour = self.mask
        if self.cfg.glove_needs_motion and foreground is not None:
            self.mask = colour.copy()
            # Blue scenery is in the long-term memory, so it is not foreground: a static distractor drops out.
            cv2.bitwise_and(self.mask, cv2.dilate(foreground, self._kernel), dst=self.mask)
        region = self.region(person)
        if region is None:
            self.ga.reset()
            return HandResult(False, None, None, 0.0, None, None)
        ii = GloveMask.integral(self.mask)
        match = self.ga.search(self.mask, ii, region)
        if match is not None and colour is not self.mask and not self._mostly_moving(colour, match):
            return HandResult(False, None, None, match.score, match, region)
        if match is None or match.score < self.cfg.found_score or match.pixels < self.min_pixels:
            return HandResult(False, None, None, match.score if match else 0.0, match, region)
        return HandResult(True, match.u, match.v, match.score, match, region)
