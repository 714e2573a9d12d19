"""How far the head turned: room corners of the memory followed into the frame, fitted by a pan-tilt rotation.

The memory is rendered at the predicted pose; its corners (not on the moving regions) are
followed into the frame with pyramidal Lucas-Kanade, and the pose that carries them onto where
they were found is fitted by Gauss-Newton over the two angles, twice, dropping the points that
disagree (the person, a bad match). Measured against the memory rather than the previous frame,
it does not drift; taken from the room only, a person walking across a still view is not a turn.
"""
from __future__ import annotations

import cv2
import numpy as np

from sensing_cpu.sphere import Pose, Sphere, rotation

#: A point agrees with the fit within this many px (plus AGREE_SLOPE of the motion: the camera sits off the axes).
AGREE_PX = 1.0
AGREE_SLOPE = 0.05
MAX_POINTS = 80
#: Corners down to this fraction of the strongest: the room's faint ones count beside a textured person.
CORNER_QUALITY = 0.001
_STEP_RAD = 1e-4  # numeric derivative of the projection by each angle
#: The view is split into this grid of cells (columns, rows) to tell how much of it a motion spans.
GRID = (4, 3)
#: A fitted turn this far (px) from the prediction is checked against a region moving over a still view.
REGION_CHECK_PX = 2.0


def _project_from(sphere: Sphere, rays_room: np.ndarray, pose: Pose) -> np.ndarray:
    return sphere.project(rays_room @ rotation(pose))


def fit_pose(sphere: Sphere, pts_a: np.ndarray, pose_a: Pose, pts_b: np.ndarray,
             min_points: int) -> tuple[Pose, int] | None:
    """The pose at which points ``pts_a`` (seen at ``pose_a``) appear at ``pts_b``, and how many agree; None if too few."""
    rays = sphere.rays(pts_a) @ rotation(pose_a).T
    d = pts_b - pts_a
    med = np.median(d, axis=0)
    # Start from the median motion: the scene moves left when the camera turns right.
    pose = np.array([pose_a[0] - med[0] / (sphere.f * max(np.cos(pose_a[1]), 0.3)), pose_a[1] - med[1] / sphere.f])
    keep = np.hypot(*(d - med).T) <= AGREE_PX + 0.15 * np.hypot(*med)  # rough agreement before the fit
    tol = AGREE_PX + AGREE_SLOPE * np.hypot(*med)
    for _ in range(2):
        if keep.sum() < min_points:
            return None
        for _ in range(3):  # Gauss-Newton on (azimuth, elevation)
            p = _project_from(sphere, rays[keep], tuple(pose))
            r = (pts_b[keep] - p).ravel()
            jac = np.stack([(_project_from(sphere, rays[keep], (pose[0] + _STEP_RAD, pose[1])) - p).ravel(),
                            (_project_from(sphere, rays[keep], (pose[0], pose[1] + _STEP_RAD)) - p).ravel()],
                           axis=1) / _STEP_RAD
            step, *_ = np.linalg.lstsq(jac, r, rcond=None)
            pose = pose + step
            if np.abs(step).max() * sphere.f < 0.01:
                break
        residual = np.hypot(*(pts_b - _project_from(sphere, rays, tuple(pose))).T)
        keep = residual <= tol
    if keep.sum() < min_points:
        return None
    return (float(pose[0]), float(pose[1])), int(keep.sum())


class ViewTurn:
    """``turn(memory, frame, keep, pose)`` -> the frame's pose, fitted from the memory rendered at ``pose``."""

    def __init__(self, sphere: Sphere, min_points: int) -> None:
        self.sphere, self.min_points = sphere, min_points
        self.points = 0   # points that agreed on the last fit

    @staticmethod
    def grey(rgb: np.ndarray) -> np.ndarray:
        return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)

    def turn(self, memory: np.ndarray, frame: np.ndarray, keep: np.ndarray, pose: Pose,
             guess_px: tuple[float, float] = (0.0, 0.0)) -> Pose | None:
        """The pose of ``frame`` (grey), given ``memory`` (grey) rendered at ``pose``; None if unsure."""
        found = cv2.goodFeaturesToTrack(memory, MAX_POINTS, CORNER_QUALITY, 4, mask=keep)
        self.points = 0
        if found is None or len(found) < self.min_points:
            return None
        pts = found.reshape(-1, 1, 2).astype(np.float32)
        # A small search first (the memory is rendered where the frame should be); a deep pyramid if that fails.
        for window_px, levels in ((9, 1), (15, 3)):
            moved, status, _ = cv2.calcOpticalFlowPyrLK(memory, frame, pts, pts + np.float32(guess_px),
                                                        winSize=(window_px, window_px), maxLevel=levels,
                                                        flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
            ok = status.ravel() == 1
            if ok.sum() < self.min_points:
                continue
            a, b = pts.reshape(-1, 2)[ok].astype(np.float64), moved.reshape(-1, 2)[ok].astype(np.float64)
            fit = fit_pose(self.sphere, a, pose, b, self.min_points)
            if fit is not None:
                self.points = fit[1]
                return self._region_or_turn(a, b, pose, fit[0])
        return None

    def _cells(self, pts: np.ndarray) -> int:
        """How many cells of the view's ``GRID`` the points fall in."""
        cols = np.clip((pts[:, 0] * GRID[0] / self.sphere.width).astype(int), 0, GRID[0] - 1)
        rows = np.clip((pts[:, 1] * GRID[1] / self.sphere.height).astype(int), 0, GRID[1] - 1)
        return len(np.unique(rows * GRID[0] + cols))

    def _region_or_turn(self, pts_a: np.ndarray, pts_b: np.ndarray, predicted: Pose, fitted: Pose) -> Pose:
        """The predicted pose when the points that agree with it span at least as much of the view as the
        fitted turn's: one region moving over a still background is a person walking, not the view turning."""
        apart_px = np.hypot(fitted[0] - predicted[0], fitted[1] - predicted[1]) * self.sphere.f
        if apart_px < REGION_CHECK_PX:
            return fitted  # a correction, not a different story
        tol = min(AGREE_PX, apart_px / 2)  # no point agrees with both
        rays = self.sphere.rays(pts_a) @ rotation(predicted).T
        turned = np.hypot(*(pts_b - _project_from(self.sphere, rays, fitted)).T) <= tol
        still = (np.hypot(*(pts_b - pts_a).T) <= tol) & ~turned
        if np.count_nonzero(still) < self.min_points:
            return fitted
        if self._cells(pts_a[still]) >= self._cells(pts_a[turned]):
            self.points = int(np.count_nonzero(still))
            return predicted
        return fitted


#: Dense refinement: ECC's stopping rule (iterations, change in px) and its smoothing.
ECC_CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)
ECC_SMOOTHING = 3


def dense_shift(memory: np.ndarray, frame: np.ndarray, keep: np.ndarray) -> tuple[tuple[float, float], float] | None:
    """How far (px) the room lies right/down in ``frame`` against ``memory`` (grey, same size) by ECC over the
    ``keep`` pixels, and the correlation reached; None if it did not converge. Every edge counts, so a bare wall's
    one edge and the floor's line pin the view where too few corners would."""
    warp = np.eye(2, 3, dtype=np.float32)
    try:
        cc, warp = cv2.findTransformECC(memory, frame, warp, cv2.MOTION_TRANSLATION, ECC_CRITERIA, keep,
                                        ECC_SMOOTHING)
    except cv2.error:
        return None
    return (float(warp[0, 2]), float(warp[1, 2])), float(cc)
