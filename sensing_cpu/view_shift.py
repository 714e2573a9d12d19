"""How far the view moved over the long-term memory (the head panned or tilted): room corners, optical flow.

Corners of the remembered room (found in the memory, kept in canvas coordinates and found again
only every ``REDETECT_FRAMES`` or when too few are in view) are followed from the memory's view
into the new frame with pyramidal Lucas-Kanade, leaving out the moving regions; the mean
displacement of the points that agree with the median is the shift. Measured against the memory
rather than the previous frame, it does not drift; taken from the room only, a person walking
across a still view is not a pan.
"""
from __future__ import annotations

import cv2
import numpy as np

#: Points further than this from the median displacement (px) are outliers (the person, a bad match).
AGREE_PX = 1.0
AGREE_SLOPE = 0.15
REDETECT_FRAMES = 30
MAX_POINTS = 80
#: At most this many (the strongest) corners in view are followed per frame.
TRACK_POINTS = 30


class ViewShift:
    """``shift(memory, frame, exclude, corner)`` -> (dx, dy) px: how far the room lies right/down in ``frame``."""

    def __init__(self, min_points: int) -> None:
        self.min_points = min_points
        self.points = 0   # points that agreed on the last shift
        self._canvas_pts: np.ndarray | None = None   # (n, 2) float32 corners in canvas coordinates
        self._age = 0
        self._kernel = np.ones((7, 7), np.uint8)

    @staticmethod
    def grey(rgb: np.ndarray) -> np.ndarray:
        return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)

    def _in_view(self, corner: tuple[int, int], shape: tuple[int, int], keep: np.ndarray | None) -> np.ndarray:
        h, w = shape
        pts = self._canvas_pts - np.float32(corner)
        ok = (pts[:, 0] >= 2) & (pts[:, 1] >= 2) & (pts[:, 0] < w - 2) & (pts[:, 1] < h - 2)
        pts = pts[ok]
        if keep is not None and len(pts):
            pts = pts[keep[pts[:, 1].astype(int), pts[:, 0].astype(int)] > 0]
        return pts[:TRACK_POINTS]  # goodFeaturesToTrack lists the strongest first

    def _detect(self, memory: np.ndarray, corner: tuple[int, int]) -> None:
        found = cv2.goodFeaturesToTrack(memory, MAX_POINTS, 0.005, 4)
        self._canvas_pts = (found.reshape(-1, 2) + np.float32(corner)) if found is not None else np.zeros((0, 2), np.float32)
        self._age = 0

    def shift(self, memory: np.ndarray, frame: np.ndarray, exclude: np.ndarray | None, corner: tuple[int, int],
              guess: tuple[float, float] = (0.0, 0.0)) -> tuple[float, float] | None:
        """Shift of ``frame`` against ``memory`` (grey uint8, the view at canvas ``corner``); None if unsure."""
        keep = None if exclude is None or not exclude.any() else (cv2.dilate(exclude, self._kernel) == 0)
        self._age += 1
        if self._canvas_pts is None or self._age > REDETECT_FRAMES:
            self._detect(memory, corner)
        pts = self._in_view(corner, memory.shape, keep)
        if len(pts) < 2 * self.min_points:
            self._detect(memory, corner)
            pts = self._in_view(corner, memory.shape, keep)
        if len(pts) < self.min_points:
            self.points = 0
            return None
        return self._follow(memory, frame, pts.reshape(-1, 1, 2), guess)

    def _follow(self, a: np.ndarray, b: np.ndarray, pts: np.ndarray,
                guess: tuple[float, float]) -> tuple[float, float] | None:
        """Lucas-Kanade from ``a`` to ``b``; the mean displacement of the points that agree with the median."""
        self.points = 0
        # A small search from the predicted shift first; a deep pyramid only if that finds no agreement.
        for window_px, levels in ((9, 1), (15, 3)):
            moved, status, _ = cv2.calcOpticalFlowPyrLK(a, b, pts, pts + np.float32(guess),
                                                        winSize=(window_px, window_px), maxLevel=levels,
                                                        flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
            d = (moved - pts).reshape(-1, 2)[status.ravel() == 1]
            if len(d) < self.min_points:
                continue
            med = np.median(d, axis=0)
            # A pan is not a pure translation at 60 deg: points far apart disagree more as the shift grows.
            agree = d[np.hypot(*(d - med).T) <= AGREE_PX + AGREE_SLOPE * np.hypot(*med)]
            if len(agree) >= self.min_points:
                self.points = len(agree)
                dx, dy = agree.mean(axis=0)
                return float(dx), float(dy)
        return None

    def between_frames(self, prev: np.ndarray, frame: np.ndarray, keep: np.ndarray,
                       guess: tuple[float, float]) -> tuple[float, float] | None:
        """The shift from the previous frame (corners anywhere, the still person's too), when the room is hidden."""
        found = cv2.goodFeaturesToTrack(prev, MAX_POINTS, 0.005, 4, mask=keep.view(np.uint8))
        if found is None or len(found) < self.min_points:
            return None
        return self._follow(prev, frame, found.reshape(-1, 1, 2), guess)
