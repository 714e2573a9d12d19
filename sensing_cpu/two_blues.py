"""Two blues in one blob: a glove held on dark-blue clothing shows as one blob of the glove's hue.

A moving-blue blob too large for a hand on the person is split by brightness (Otsu's threshold on its
pixels' HSV value): when its two classes are far apart (the darker's mean under ``DARK_SHARE`` of the
brighter's), they are two objects and the darker one (clothing in shade is darker than a lit glove, and
a glove darker than its surround stands out from it by the same rule) leaves the mask; the glove then
shows alone and its own colour is learnt (``glove_hsv.GloveMask.learn``). A blob of one blue is kept whole.
"""
from __future__ import annotations

import cv2
import numpy as np

from sensing_cpu.components import components

#: The darker class's mean value under this share of the brighter's: two objects, not shading.
DARK_SHARE = 0.6


def drop_darker_blue(mask: np.ndarray, value: np.ndarray, limit_px: float) -> int:
    """Clear, in place, the darker class of each blob of ``mask`` (0/1) larger than ``limit_px`` whose value
    (``value``, the HSV V channel) splits in two far-apart classes; the number of pixels cleared."""
    x, y, w, h = cv2.boundingRect(mask)
    if w * h <= limit_px:
        return 0
    roi, vals = mask[y:y + h, x:x + w], value[y:y + h, x:x + w]
    n, labels, stats, _ = components(roi)
    cleared = 0
    for b in range(1, n):
        if stats[b, cv2.CC_STAT_AREA] <= limit_px:
            continue
        inside = labels == b
        v = vals[inside].reshape(-1, 1)
        cut, _ = cv2.threshold(v, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        dark, bright = v[v <= cut], v[v > cut]
        if len(dark) == 0 or len(bright) == 0 or dark.mean() >= DARK_SHARE * bright.mean():
            continue
        drop = inside & (vals <= cut)
        roi[drop] = 0
        cleared += int(np.count_nonzero(drop))
    return cleared
