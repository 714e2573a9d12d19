"""The blue-glove colour mask: RGB -> HSV, then thresholds (paper section 2.1), and its integral image.

Besides the configured band, the mask learns the glove's own saturation and brightness from the frames
where it was found alone (``learn``): blues duller or darker than the glove by a margin (a navy jacket,
a pale blue wall) leave the mask. Only floors are learnt, never a band around the glove, so a wrong
sample can only let more in; the floors relax to the configured ones while the glove is not found.
"""
from __future__ import annotations

import cv2
import numpy as np

from common.config.perception import SensingConfig

#: The learnt floors: this share of the glove's 20th-percentile saturation / value (its shading and a 30 %
#: light drop stay above them; a blue of the glove's hue but duller or darker falls below).
SAT_SHARE, VAL_SHARE = 0.85, 0.75
#: Per found frame, the floors move this share of the way to the new sample; per frame without, they
#: relax this share of the way back to the configured floors.
LEARN_RATE, RELAX_RATE = 0.2, 0.005


class GloveMask:
    """Turns an RGB frame into a 0/1 mask of glove-coloured pixels and the mask's integral image."""

    def __init__(self, cfg: SensingConfig) -> None:
        self.base = np.array([cfg.hue_min, cfg.sat_min, cfg.val_min], dtype=np.float64)
        self.floor = self.base.copy()
        self.lower = self.base.astype(np.uint8)
        self.upper = np.array([cfg.hue_max, 255, 255], dtype=np.uint8)
        self.learnt = False
        self.hsv: np.ndarray | None = None  # the last frame's HSV

    def _set_floor(self, floor: np.ndarray) -> None:
        self.floor = floor
        self.lower = np.rint(floor).astype(np.uint8)

    def mask(self, rgb: np.ndarray, keep: bool = True) -> np.ndarray:
        """uint8 mask, 1 where the pixel's hue, saturation and value are the glove's (``keep``: the frame's HSV
        is what ``learn`` samples; a window measured again at full resolution is not)."""
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        if keep:
            self.hsv = hsv
        return cv2.inRange(hsv, self.lower, self.upper) // 255

    def learn(self, glove: np.ndarray | None, window: tuple[int, int, int, int] = (0, 0, 0, 0)) -> None:
        """Move the floors towards the glove's, from the last frame's pixels where ``glove`` (0/1, the
        ``window`` x0, y0, x1, y1 of the frame) is set; ``None``: the glove was not found (the floors relax)."""
        if glove is None or self.hsv is None:
            if self.learnt:
                self._set_floor(self.floor + RELAX_RATE * (self.base - self.floor))
            return
        x0, y0, x1, y1 = window
        pixels = self.hsv[y0:y1, x0:x1][glove > 0]
        if len(pixels) < 8:
            return
        k = len(pixels) // 5  # the 20th percentile, in linear time
        s20, v20 = np.partition(pixels[:, 1], k)[k], np.partition(pixels[:, 2], k)[k]
        floor = self.floor.copy()
        floor[1:] += LEARN_RATE * (np.maximum(self.base[1:], (SAT_SHARE * s20, VAL_SHARE * v20)) - floor[1:])
        self._set_floor(floor)
        self.learnt = True

    @staticmethod
    def integral(mask01: np.ndarray) -> np.ndarray:
        """(h+1, w+1) int32 summed-area table: any box sum in four look-ups."""
        return cv2.integral(mask01, sdepth=cv2.CV_32S)
