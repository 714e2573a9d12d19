"""Connected components of a binary mask, with their stats: the one labelling every sensing stage uses.

OpenCV's default for 8-connectivity (Spaghetti) measured 90-120 us on a 160x120 mask here, one
thread; Grana's block-based labelling (BBDT) gives the same labels and stats in 40-60 us, and
half the time at 640x480 (``python bench/bench_sensing.py`` shows the pipeline's share).
"""
from __future__ import annotations

import cv2
import numpy as np


def components(mask: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """8-connected components of ``mask`` (uint8): count (background included), labels, stats, centroids."""
    return cv2.connectedComponentsWithStatsWithAlgorithm(mask, 8, cv2.CV_32S, cv2.CCL_GRANA)
