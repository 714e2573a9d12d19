"""On the cylinder a pan is a pure sideways shift (on the flat image the edges move further than the centre)."""
from __future__ import annotations

import math

import numpy as np

from sensing_cpu.cylinder import Cylinder

W, H, HFOV_DEG = 160, 120, 60.0
F_PX = (W / 2) / math.tan(math.radians(HFOV_DEG) / 2)


def room(pan_rad: float) -> np.ndarray:
    """What the camera sees of a room painted by azimuth (smooth stripes), turned by ``pan_rad``."""
    u = np.arange(W) + 0.5 - W / 2
    azimuth = np.arctan2(u, F_PX) + pan_rad
    row = (127 + 60 * np.sin(azimuth * 9) + 40 * np.sin(azimuth * 23 + 1.0)).astype(np.float32)
    return np.repeat(np.repeat(row[None, :, None], H, axis=0), 3, axis=2).astype(np.uint8)


def column_shift(a: np.ndarray, b: np.ndarray, cols: slice) -> float:
    """The sub-pixel shift that best maps row profile a onto b over the given columns."""
    shifts = np.linspace(-25, 25, 2001)
    x = np.arange(a.shape[0], dtype=float)
    errors = [np.mean((np.interp(x[cols] - s, x, a) - b[cols]) ** 2) for s in shifts]
    return float(shifts[int(np.argmin(errors))])


def test_pan_is_a_uniform_shift_on_the_cylinder():
    cyl = Cylinder(W, H, HFOV_DEG)
    pan = 0.1
    a = cyl.warp(room(0.0))[H // 2, :, 0].astype(float)
    b = cyl.warp(room(pan))[H // 2, :, 0].astype(float)
    centre = column_shift(a, b, slice(60, 100))
    edge = column_shift(a, b, slice(25, 50))
    assert abs(centre - (-F_PX * pan)) < 0.5, centre
    assert abs(edge - centre) < 0.5, (edge, centre)
    # On the flat image the same pan moves the edge clearly further than the centre.
    fa, fb = room(0.0)[H // 2, :, 0].astype(float), room(pan)[H // 2, :, 0].astype(float)
    assert abs(column_shift(fa, fb, slice(5, 30)) - column_shift(fa, fb, slice(60, 100))) > 1.5


def test_unwarp_returns_a_mask_to_its_pixels():
    cyl = Cylinder(W, H, HFOV_DEG)
    mask = np.zeros((H, W), np.uint8)
    mask[40:80, 30:70] = 1
    back = cyl.unwarp(cyl.warp(mask))
    assert np.mean(back[40:80, 30:70]) > 0.95 and back.sum() < 1.1 * mask.sum()
