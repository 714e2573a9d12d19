"""The blue-glove colour mask: RGB -> HSV, then thresholds (paper section 2.1), and its integral image."""
from __future__ import annotations

import cv2
import numpy as np

from common.config.perception import SensingConfig


class GloveMask:
    """Turns an RGB frame into a 0/1 mask of glove-coloured pixels and the mask's integral image."""

    def __init__(self, cfg: SensingConfig) -> None:
        self.lower = np.array([cfg.hue_min, cfg.sat_min, cfg.val_min], dtype=np.uint8)
        self.upper = np.array([cfg.hue_max, 255, 255], dtype=np.uint8)

    def mask(self, rgb: np.ndarray) -> np.ndarray:
        """uint8 mask, 1 where the pixel's hue, saturation and value are the glove's."""
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        return cv2.inRange(hsv, self.lower, self.upper) // 255

    @staticmethod
    def integral(mask01: np.ndarray) -> np.ndarray:
        """(h+1, w+1) int32 summed-area table: any box sum in four look-ups."""
        return cv2.integral(mask01, sdepth=cv2.CV_32S)
