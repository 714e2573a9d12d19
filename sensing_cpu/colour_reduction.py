"""Colour reduction before the differential extraction (paper section 2.1, Fig. 3 B "reduced colors image").

The paper shows the camera image reduced to a few colours before it is compared with the
long-term memory, and says no more. We take the plainest reading: each of R, G, B quantised
to ``levels`` equal bins, every value replaced by its bin's centre (``levels``^3 colours).
One 256-entry look-up table applied with ``cv2.LUT`` (a few microseconds at 160x120).
Bin centres, not the ends of the range, keep the reduced image's mean brightness the frame's.
"""
from __future__ import annotations

import cv2
import numpy as np

#: ``levels`` that mean "no reduction": 0 (off) and 256 (every value its own bin).
OFF = (0, 256)


def reduction_lut(levels: int) -> np.ndarray:
    """The 256-entry table: value v -> centre of its bin among ``levels`` equal bins of 0..255."""
    if not 2 <= levels <= 256:
        raise ValueError(f"levels must be 2..256, got {levels}")
    bins = np.arange(256) * levels // 256
    first = np.searchsorted(bins, bins, side="left")        # the bin's lowest value
    last = np.searchsorted(bins, bins, side="right") - 1    # ... and its highest
    return ((first + last) // 2).astype(np.uint8)           # the middle value, inside the bin


class ColourReduction:
    """``reduce(rgb)``: the image in ``levels`` levels per channel; the image itself when off (no copy)."""

    def __init__(self, levels: int) -> None:
        self.levels = int(levels)
        self.on = self.levels not in OFF
        self._lut = reduction_lut(self.levels) if self.on else None

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """Any uint8 image (H, W) or (H, W, C): same shape and dtype, each value replaced by its bin's centre."""
        if self._lut is None:
            return image
        return cv2.LUT(image, self._lut)

    def __repr__(self) -> str:
        return f"ColourReduction(levels={self.levels})"
