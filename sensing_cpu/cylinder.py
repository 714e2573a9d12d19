"""The camera image on a cylinder about the camera's vertical axis: there a pan is a pure sideways shift.

At 60 deg a pan of a quarter of the field of view moves the image edge ~50 % further than its
centre, so a flat memory shifted by one translation tears; on the cylinder (radius = focal
length, one column per focal-length-th of a radian) the same pan moves every column alike.
"""
from __future__ import annotations

import math

import cv2
import numpy as np


class Cylinder:
    """``warp(rgb)`` onto the cylinder and ``unwarp(mask)`` back, both with maps made once for the image size."""

    def __init__(self, width: int, height: int, hfov_deg: float) -> None:
        self.width, self.height = width, height
        f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        cx, cy = width / 2.0, height / 2.0
        # Cylinder pixel (jc, ic) centre: azimuth a = (jc + 0.5 - cx) / f, height h = (ic + 0.5 - cy) / f.
        jc, ic = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
        a = (jc + 0.5 - cx) / f
        h = (ic + 0.5 - cy) / f
        x = f * np.tan(np.clip(a, -1.5, 1.5))
        y = f * h / np.cos(a)
        # Fixed-point maps: remap is ~3x faster with them.
        self._to_cyl = cv2.convertMaps((cx + x - 0.5).astype(np.float32), (cy + y - 0.5).astype(np.float32),
                                       cv2.CV_16SC2)
        inside = (np.abs(a) < 1.5) & (cx + x >= 0) & (cx + x <= width) & (cy + y >= 0) & (cy + y <= height)
        #: 1 where a cylinder pixel sees the image (a barrel-shaped region, less a 1 px rim).
        self.valid = cv2.erode(inside.astype(np.uint8), np.ones((3, 3), np.uint8))
        # Image pixel (j, i) centre -> its place on the cylinder.
        j, i = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
        xi, yi = j + 0.5 - cx, i + 0.5 - cy
        ai = np.arctan2(xi, f)
        hi = yi * np.cos(ai) / f
        self._to_img = cv2.convertMaps((cx + f * ai - 0.5).astype(np.float32), (cy + f * hi - 0.5).astype(np.float32),
                                       cv2.CV_16SC2)

    def warp(self, image: np.ndarray) -> np.ndarray:
        """The image resampled onto the cylinder (bilinear; only ``valid`` pixels see the image)."""
        # The rim blended with the border is outside ``valid``; a constant border is the fast path.
        return cv2.remap(image, *self._to_cyl, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)

    def unwarp(self, mask: np.ndarray) -> np.ndarray:
        """A cylinder mask back in image pixels (nearest neighbour)."""
        return cv2.remap(mask, self._to_img[0], None, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)


class Flat:
    """The same interface for a camera whose memory need not follow the view: the image as it is."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        self.valid = np.ones((height, width), np.uint8)

    @staticmethod
    def warp(image: np.ndarray) -> np.ndarray:
        return image

    @staticmethod
    def unwarp(mask: np.ndarray) -> np.ndarray:
        return mask
