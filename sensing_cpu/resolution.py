"""Which stage runs at which resolution: search on the frame reduced to the paper's size, the glove refined in full.

Human search, the glove's colour mask, its blob identity and SSGA-1 run on the frame reduced by a
whole factor to at most ``sensing.process_width`` px wide (the paper's 160x120; ``cv2.INTER_AREA``
averages each k x k block, so a pixel's colour is its block's). The glove's centre is then measured
again at full resolution inside its template's window: the glove colour there, kept to the reduced
final mask's pixels grown by one (the moving blue of the glove, the other objects left out).
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from sensing_cpu.glove_hsv import GloveMask
from sensing_cpu.ssga1 import Match


def reduction_factor(width: int, process_width: int) -> int:
    """The whole factor a ``width``-px frame is reduced by to be at most ``process_width`` wide (0: none)."""
    if process_width <= 0 or width <= process_width:
        return 1
    return int(math.ceil(width / process_width))


def reduce(image: np.ndarray, k: int) -> np.ndarray:
    """The frame k times smaller each way (block means; a remainder of fewer than k rows or columns is cut)."""
    if k == 1:
        return image
    h, w = image.shape[:2]
    return cv2.resize(image[:h - h % k, :w - w % k], (w // k, h // k), interpolation=cv2.INTER_AREA)


class FullResolutionGlove:
    """The glove's centre at full resolution, from a match found on the frame reduced by ``k``."""

    def __init__(self, colour: GloveMask, k: int) -> None:
        self.colour, self.k = colour, k
        self._grow = np.ones((3, 3), np.uint8)

    def refine(self, image: np.ndarray, reduced_mask: np.ndarray, match: Match, scale: float = 1.3) -> tuple[float, float]:
        """(u, v) full-resolution px: the centroid of glove pixels in the match's window (scale x r + 1, reduced px)."""
        k = self.k
        rh, rw = reduced_mask.shape
        half = scale * match.r + 1.0
        x0, x1 = max(int(match.u - half), 0), min(int(math.ceil(match.u + half)), rw)
        y0, y1 = max(int(match.v - half), 0), min(int(math.ceil(match.v + half)), rh)
        if x1 <= x0 or y1 <= y0:
            return match.u * k, match.v * k
        gate = cv2.dilate(reduced_mask[y0:y1, x0:x1], self._grow)
        gate = cv2.resize(gate, ((x1 - x0) * k, (y1 - y0) * k), interpolation=cv2.INTER_NEAREST)
        crop = image[y0 * k:y1 * k, x0 * k:x1 * k]
        mask = self.colour.mask(crop, keep=False)[:gate.shape[0], :gate.shape[1]] & gate[:crop.shape[0], :crop.shape[1]]
        m = cv2.moments(mask, binaryImage=True)
        if m["m00"] <= 0:
            return match.u * k, match.v * k
        return x0 * k + m["m10"] / m["m00"] + 0.5, y0 * k + m["m01"] / m["m00"] + 0.5
