"""The tracker a user would write instead of SSGA-1: HSV inRange, largest blob, its centroid (bench baseline)."""
from __future__ import annotations

import cv2
import numpy as np

from common.config.perception import SensingConfig
from sensing_cpu.glove_hsv import GloveMask


class BlobCentroid:
    """Same HSV thresholds as the pipeline; no person region, no template, no memory."""

    def __init__(self, cfg: SensingConfig | None = None, min_pixels: int = 20) -> None:
        self.colour = GloveMask(cfg or SensingConfig())
        self.min_pixels = min_pixels

    def track(self, rgb: np.ndarray) -> tuple[bool, float | None, float | None]:
        mask = self.colour.mask(rgb)
        n, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            return False, None, None
        best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        if stats[best, cv2.CC_STAT_AREA] < self.min_pixels:
            return False, None, None
        u, v = centroids[best]
        return True, float(u) + 0.5, float(v) + 0.5
