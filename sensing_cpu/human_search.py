"""Human search by long-term memory and differential extraction (paper section 2.1).

The long-term memory is a background image learnt slowly (fast where nothing moves, almost
not at all under the foreground); a frame's difference from it, thresholded and cleaned,
gives the moving regions, and the largest one is the person.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from common.config.perception import SensingConfig


@dataclass
class Person:
    """The largest moving region: box [x, y, w, h] and centroid [u, v] in pixels."""

    bbox: list[float]
    centroid: list[float]
    area_px: int


class HumanSearch:
    """Background model + differential extraction; ``update(rgb)`` returns the person or None."""

    #: Brightness ratios closer to 1 than this are left to the running average.
    GAIN_DEADBAND = 0.03

    def __init__(self, cfg: SensingConfig) -> None:
        self.cfg = cfg
        self.background: np.ndarray | None = None
        self.relearns = 0
        self.foreground: np.ndarray | None = None
        self._kernel = np.ones((3, 3), np.uint8)

    def reset(self) -> None:
        self.background = None

    def update(self, rgb: np.ndarray) -> Person | None:
        """Compare with the long-term memory, then let the memory learn from this frame."""
        if self.background is None or self.background.shape != rgb.shape:
            self.background = rgb.astype(np.float32)
            self.foreground = np.zeros(rgb.shape[:2], np.uint8)
            return None
        self._follow_light(rgb)
        diff = cv2.absdiff(rgb, cv2.convertScaleAbs(self.background))
        if diff.ndim == 3:
            r, g, b = cv2.split(diff)
            diff = cv2.max(cv2.max(r, g), b)
        _, fg = cv2.threshold(diff, self.cfg.difference_threshold, 1, cv2.THRESH_BINARY)
        fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, self._kernel)   # speckle away
        fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, self._kernel, iterations=2)  # close the body's gaps
        area = fg.size
        if cv2.countNonZero(fg) > self.cfg.relearn_fraction * area:
            # The whole view changed at once (the head panned, the light switched): start over.
            self.relearns += 1
            self.background = rgb.astype(np.float32)
            self.foreground = np.zeros_like(fg)
            return None
        self.foreground = fg
        self._learn(rgb, fg)
        n, labels, stats, centroids = cv2.connectedComponentsWithStats(fg, connectivity=8)
        if n <= 1:
            return None
        best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        x, y, w, h, a = (int(v) for v in stats[best])
        if a < self.cfg.min_person_fraction * area:
            return None
        cu, cv_ = centroids[best]
        return Person([float(x), float(y), float(w), float(h)], [float(cu) + 0.5, float(cv_) + 0.5], a)

    def _follow_light(self, rgb: np.ndarray) -> None:
        """Global gain compensation: scale the memory by the median brightness ratio (a light switched)."""
        frame_s = rgb[::4, ::4].astype(np.float32).sum(axis=-1) + 1.0
        bg_s = self.background[::4, ::4].sum(axis=-1) + 1.0
        gain = float(np.median(frame_s / bg_s))
        if abs(gain - 1.0) > self.GAIN_DEADBAND:
            self.background *= gain
            np.minimum(self.background, 255.0, out=self.background)

    def _learn(self, rgb: np.ndarray, fg: np.ndarray) -> None:
        """Selective running average: rate ``background_rate`` on background, ``foreground_rate`` on people."""
        cv2.accumulateWeighted(rgb, self.background, self.cfg.background_rate, mask=1 - fg)
        if self.cfg.foreground_rate > 0:
            cv2.accumulateWeighted(rgb, self.background, self.cfg.foreground_rate, mask=fg)
