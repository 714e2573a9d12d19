"""Reproduction fidelity: how closely the robot's hand path follows the person's, in shape and in timing.

The robot faces the person, so it reproduces a mirror image: what the camera sees at the
image's left the robot does to its own left. Both paths are therefore compared as the robot
sees them: the person's in image coordinates (u right, v down, taken as (u, -v)), the robot
hand's in the vertical plane facing the person (the base frame's y-z plane, taken as (-y, z):
the robot's left at the viewer's left, up at the top). Shape: Procrustes with rotation and
scale only (no reflection) on both paths resampled evenly by arc length. Timing: the time at
which each hand reaches the same fraction of its path, as a fraction of the gesture's duration.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.errors import HubotError

#: Points each path is resampled to (by arc length) for the shape comparison.
SHAPE_POINTS = 64
#: Fractions of the path length at which the two hands' times are compared.
TIMING_POINTS = 101
#: The robot's path may be turned by at most this much (deg) against the person's and still keep direction.
DIRECTION_MAX_ROTATION_DEG = 45.0


class FidelityError(HubotError):
    """Paths that cannot be compared (wrong shape, not finite, too short, times not increasing)."""


@dataclass(frozen=True)
class FidelityResult:
    """Shape and timing agreement of a reproduction with its demonstration."""

    disparity: float           # Procrustes disparity in [0, 1]: 0 = same shape (rotation and scale aside)
    rotation_deg: float        # the rotation that best maps the person's path onto the robot's
    scale: float               # robot path size / person path size (m per px), for information
    direction_kept: bool       # no turn beyond DIRECTION_MAX_ROTATION_DEG (a reversed or flipped path fails)
    timing_error: float        # worst time offset at equal path fraction / the person's duration
    timing_error_mean: float   # the same, averaged along the path
    duration_ratio: float      # robot duration / person duration


def _check(path: np.ndarray, times: np.ndarray, dims: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    path = np.asarray(path, dtype=float)
    times = np.asarray(times, dtype=float)
    if path.ndim != 2 or path.shape[1] != dims or len(path) < 2 or not np.all(np.isfinite(path)):
        raise FidelityError(f"{what} path must be a finite array (n >= 2, {dims}), got shape {path.shape}")
    if times.shape != (len(path),) or not np.all(np.isfinite(times)) or np.any(np.diff(times) < 0) \
            or times[-1] <= times[0]:
        raise FidelityError(f"{what} times must be one non-decreasing time per sample, spanning > 0 s")
    return path, times - times[0]


def _arc_fraction(path: np.ndarray) -> np.ndarray:
    """Cumulative arc length (n,) as a fraction of the whole."""
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    if cum[-1] <= 0.0:
        raise FidelityError("a path that does not move has no shape to compare")
    return cum / cum[-1]


def resample_by_arc_length(path: np.ndarray, points: int = SHAPE_POINTS) -> np.ndarray:
    """``points`` positions evenly spaced along a polyline (n, d)."""
    frac = _arc_fraction(path)
    s = np.linspace(0.0, 1.0, points)
    return np.stack([np.interp(s, frac, path[:, d]) for d in range(path.shape[1])], axis=-1)


def procrustes(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """Rotation-and-scale Procrustes of b onto a, both (n, 2): (disparity, rotation of a onto b in deg, size ratio).

    Disparity as scipy's: both centred and scaled to unit Frobenius norm, the sum of squared
    differences left after the best rotation (reflections excluded: det(R) = +1).
    """
    a0, b0 = a - a.mean(axis=0), b - b.mean(axis=0)
    na, nb = np.linalg.norm(a0), np.linalg.norm(b0)
    if na <= 0 or nb <= 0:
        raise FidelityError("a path that does not move has no shape to compare")
    a0, b0 = a0 / na, b0 / nb
    u, s, vt = np.linalg.svd(a0.T @ b0)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    r = u @ np.diag([1.0, d]) @ vt  # a0 @ r ~ b0, a proper rotation
    disparity = max(0.0, 1.0 - float(s[0] + d * s[1]) ** 2)
    return disparity, float(np.degrees(np.arctan2(r[0, 1], r[0, 0]))), float(nb / na)


def view_of_person(person_uv: np.ndarray) -> np.ndarray:
    """The person's image path (n, 2) as the robot sees it, (u, -v): right and up positive."""
    return np.asarray(person_uv, dtype=float) * [1.0, -1.0]


def view_of_robot(robot_xyz: np.ndarray) -> np.ndarray:
    """The robot hand path (n, 3) in the vertical plane facing the person, (-y, z), as the camera sees it."""
    xyz = np.asarray(robot_xyz, dtype=float)
    return np.stack([-xyz[:, 1], xyz[:, 2]], axis=-1)


def _times_at_fractions(path: np.ndarray, times: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """When the hand first reaches each fraction of its path length."""
    frac = _arc_fraction(path)
    frac, first = np.unique(frac, return_index=True)  # a resting hand: take the time it arrived
    return np.interp(fractions, frac, times[first])


def compare_paths(person_uv, person_t, robot_xyz, robot_t, arm: str, *,
                  image_size: tuple[int, int] = (160, 120)) -> FidelityResult:
    """Shape and timing agreement of a robot hand path (n, 3) m at ``robot_t`` with a glove path (k, 2) px."""
    if arm not in ("right", "left"):
        raise FidelityError(f"arm must be 'right' or 'left', got {arm!r}")
    person, person_t = _check(person_uv, person_t, 2, "person")
    robot, robot_t = _check(robot_xyz, robot_t, 3, "robot")
    if np.any(person < -1) or np.any(person[:, 0] > image_size[0] + 1) or np.any(person[:, 1] > image_size[1] + 1):
        raise FidelityError(f"person path leaves the {image_size[0]}x{image_size[1]} image")
    p2, r2 = view_of_person(person), view_of_robot(robot)
    disparity, rotation_deg, scale = procrustes(resample_by_arc_length(p2), resample_by_arc_length(r2))
    fractions = np.linspace(0.0, 1.0, TIMING_POINTS)
    offsets = np.abs(_times_at_fractions(p2, person_t, fractions) - _times_at_fractions(r2, robot_t, fractions))
    duration = float(person_t[-1])
    return FidelityResult(disparity=disparity, rotation_deg=rotation_deg, scale=scale,
                          direction_kept=abs(rotation_deg) <= DIRECTION_MAX_ROTATION_DEG,
                          timing_error=float(offsets.max() / duration),
                          timing_error_mean=float(offsets.mean() / duration),
                          duration_ratio=float(robot_t[-1] / duration))
