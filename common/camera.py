"""The head camera as a pinhole: field of view, image size and projection, shared by sensing, motion and the sim.

Camera frame: x right, y down, z forward (OpenCV). Pixel indices follow OpenCV too: the centre
of pixel j is j, so pixel j spans [j - 0.5, j + 0.5). Messages that give a point in continuous
image coordinates (pixel j spans [j, j + 1), e.g. ``HumanObservation.centroid``) are 0.5 larger.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraModel:
    """An ideal pinhole with square pixels and the principal point at the image centre."""

    #: Horizontal field of view (deg), edge to edge of the image.
    hfov_deg: float
    width_px: int
    height_px: int

    def __post_init__(self) -> None:
        if not 0.0 < self.hfov_deg < 180.0:
            raise ValueError(f"CameraModel: hfov_deg = {self.hfov_deg!r} must be in (0, 180)")
        if self.width_px <= 0 or self.height_px <= 0:
            raise ValueError(f"CameraModel: image size {self.width_px}x{self.height_px} must be positive")

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (the same along both axes)."""
        return (self.width_px / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def cx(self) -> float:
        """Principal point, column: the image's centre line (between two pixels for an even width)."""
        return self.width_px / 2.0

    @property
    def cy(self) -> float:
        """Principal point, row."""
        return self.height_px / 2.0

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view (deg), edge to edge of the image."""
        return math.degrees(2.0 * math.atan((self.height_px / 2.0) / self.focal_px))

    def scaled(self, width_px: int, height_px: int) -> CameraModel:
        """The same lens at another image size (a resized frame): the horizontal field of view is kept."""
        return CameraModel(self.hfov_deg, width_px, height_px)

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Camera-frame rays (..., 3), z = 1, through pixel points (..., 2) (the centre of pixel j is j)."""
        uv = np.asarray(uv)  # float32 stays float32, as the caller's points
        f = self.focal_px
        x = (uv[..., 0] + 0.5 - self.cx) / f
        y = (uv[..., 1] + 0.5 - self.cy) / f
        return np.stack([x, y, np.ones_like(x)], axis=-1)

    def project(self, rays_cam: np.ndarray) -> np.ndarray:
        """Pixel points (..., 2) of camera-frame rays or points (..., 3) in front of the camera (z > 0)."""
        rays_cam = np.asarray(rays_cam)
        f = self.focal_px
        z = np.maximum(rays_cam[..., 2], 1e-6)
        return np.stack([self.cx + f * rays_cam[..., 0] / z - 0.5,
                         self.cy + f * rays_cam[..., 1] / z - 0.5], axis=-1)
