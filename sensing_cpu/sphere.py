"""The long-term memory as a panorama of the room by direction: azimuth and elevation at f px per radian.

The head turns the camera about its axes (pan about the vertical, then tilt), so every view is
the panorama seen through one rotation, whatever the pan, the tilt or the place in the 60 deg
view; a flat or cylindrical memory shifted by a translation tears at the edges once the head
tilts. A *pose* (azimuth, elevation) in rad is where the optical axis points, + right and + down
in image terms, relative to where the memory began. The view's pixels map to rays through the
shared pinhole (``common.camera.CameraModel``, OpenCV pixels: the centre of pixel j is j); the
camera's few cm off the head's axes are left out.
"""
from __future__ import annotations

import math

import numpy as np

from common.camera import CameraModel

Pose = tuple[float, float]


def rotation(pose: Pose) -> np.ndarray:
    """Camera -> room rotation: tilt about the camera's x axis (+ down), then pan about the vertical (+ right)."""
    a, e = pose
    ca, sa, ce, se = math.cos(a), math.sin(a), math.cos(e), math.sin(e)
    pan = np.array([[ca, 0.0, sa], [0.0, 1.0, 0.0], [-sa, 0.0, ca]])
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, ce, se], [0.0, -se, ce]])
    return pan @ tilt


class Sphere:
    """Maps between the view of ``camera`` at a pose and a panorama ``margin`` view heights taller each side.

    ``around``: the panorama covers the whole circle of azimuth (its columns are a whole turn, so
    rolling it is an exact turn of the room); else it is ``margin`` view widths wider each side.
    """

    def __init__(self, camera: CameraModel, margin: float, around: bool = True) -> None:
        self.camera = camera
        width, height = camera.width_px, camera.height_px
        self.width, self.height = width, height
        self.f, self.cx, self.cy = camera.focal_px, camera.cx, camera.cy
        my = int(margin * height)
        columns = int(round(2.0 * math.pi * self.f)) if around else width + 2 * int(margin * width)
        self.around = around
        #: (rows, columns) of the panorama.
        self.shape = (height + 2 * my, columns)
        #: Panorama columns per radian of azimuth (a whole turn is a whole number of columns when ``around``).
        self.fa = columns / (2.0 * math.pi) if around else self.f
        self._centre = (self.shape[1] / 2.0, self.shape[0] / 2.0)  # panorama coordinates of pose (0, 0)
        j, i = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
        self._rays = self.rays(np.stack([j, i], axis=-1))  # (h, w, 3) camera rays of the view's pixels
        self._rays32 = self._rays.astype(np.float32)
        az = (np.arange(self.shape[1]) + 0.5 - self._centre[0]) / self.fa
        el = (np.arange(self.shape[0]) + 0.5 - self._centre[1]) / self.f
        # (rows, columns, 3) room rays of the panorama's pixels, float32: made once.
        self._room = np.stack([np.cos(el)[:, None] * np.sin(az)[None, :],
                               np.broadcast_to(np.sin(el)[:, None], self.shape),
                               np.cos(el)[:, None] * np.cos(az)[None, :]], axis=-1).astype(np.float32)

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Camera-frame rays (..., 3) through image points (..., 2): the camera model's."""
        return self.camera.rays(uv)

    def project(self, rays_cam: np.ndarray) -> np.ndarray:
        """Image points (..., 2) of camera-frame rays (..., 3) in front of the camera: the camera model's."""
        return self.camera.project(rays_cam)

    def view_maps(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """For each view pixel, where in the panorama it looks (x, y maps for ``cv2.remap``)."""
        w = self._rays32 @ rotation(pose).T.astype(np.float32)  # float32: 6e-5 px off float64, 2.5x faster
        x, y, z = w[..., 0], w[..., 1], w[..., 2]
        az = np.arctan2(x, z)
        el = np.arctan2(y, np.sqrt(x * x + z * z))
        return ((self._centre[0] - 0.5) + np.float32(self.fa) * az, (self._centre[1] - 0.5) + np.float32(self.f) * el)

    @staticmethod
    def footprint(maps: tuple[np.ndarray, np.ndarray]) -> tuple[int, int, int, int]:
        """The panorama rectangle (x0, y0, x1, y1), exclusive ends, that the view's maps fall in."""
        mx, my = maps
        return (int(math.floor(mx.min())), int(math.floor(my.min())),
                int(math.ceil(mx.max())) + 1, int(math.ceil(my.max())) + 1)

    def contains(self, rect: tuple[int, int, int, int]) -> bool:
        """The rectangle lies inside the panorama (and does not wrap round its seam, which spans it all)."""
        x0, y0, x1, y1 = rect
        return (x0 >= 0 and y0 >= 0 and x1 <= self.shape[1] and y1 <= self.shape[0]
                and (not self.around or x1 - x0 < self.shape[1] // 2))

    def panorama_maps(self, pose: Pose, rect: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each panorama pixel of ``rect``, where in the view it lies (x, y maps) and 1 where inside the view."""
        x0, y0, x1, y1 = rect
        cam = self._room[y0:y1, x0:x1] @ rotation(pose).astype(np.float32)  # R^T applied to each ray
        z = np.maximum(cam[..., 2], 1e-3)
        u = (self.cx - 0.5) + self.f * cam[..., 0] / z
        v = (self.cy - 0.5) + self.f * cam[..., 1] / z
        inside = (cam[..., 2] > 1e-3) & (u >= 0) & (u <= self.width - 1) & (v >= 0) & (v <= self.height - 1)
        return u, v, inside.view(np.uint8)
