"""Human search by long-term memory and differential extraction (paper section 2.1).

The long-term memory is a background image learnt slowly (fast where nothing moves, almost
not at all under the person); a frame's difference from it, thresholded and cleaned, gives the
moving regions, and the largest one is the person. The memory is a canvas wider than the view,
kept on a cylinder about the camera's vertical axis (``cylinder.py``), where a pan is a shift:
when the head pans or tilts, the shift (room corners followed by optical flow, ``view_shift.py``)
moves the view over the canvas, so what scrolls out is remembered and what comes into view for
the first time is seeded from the frame. Outputs (box, centroid, masks) are in image pixels.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from common.config.perception import SensingConfig
from sensing_cpu.cylinder import Cylinder, Flat
from sensing_cpu.view_shift import ViewShift


#: The view counts as still after this many frames that moved less than STILL_PX each ...
STILL_AFTER, STILL_PX = 5, 0.05
#: ... and is then checked every STILL_CHECK_EVERY-th frame.
STILL_CHECK_EVERY = 3


@dataclass
class Person:
    """The largest moving region: box [x, y, w, h] and centroid [u, v] in pixels."""

    bbox: list[float]
    centroid: list[float]
    area_px: int


class HumanSearch:
    """Background canvas + differential extraction; ``update(rgb)`` returns the person or None."""

    #: Brightness ratios closer to 1 than this are left to the running average.
    GAIN_DEADBAND = 0.03

    def __init__(self, cfg: SensingConfig) -> None:
        self.cfg = cfg
        self.canvas: np.ndarray | None = None   # float32 (H, W, 3): the remembered room, on the cylinder
        self.known: np.ndarray | None = None    # uint8 (H, W): 1 where the canvas has been seen
        self.offset = np.zeros(2)               # the view's top-left corner in the canvas (x, y) px
        self.relearns = 0
        #: The moving regions of the last frame (0/1, image pixels).
        self.foreground: np.ndarray | None = None
        #: The person's region of the foreground (0/1, image pixels), None when no person was found.
        self.person_mask: np.ndarray | None = None
        #: How far the room moved on the cylinder since the last frame (dx, dy) px: nonzero while the head moves.
        self.view_shift = (0.0, 0.0)
        self._cyl: Cylinder | Flat | None = None
        self._still_frames = 0  # frames since the view last moved
        self._light_idx: tuple | None = None  # (cylinder, sub-sampled pixels it sees) for the gain
        self._fg_cyl: np.ndarray | None = None
        self._shifter: ViewShift | None = None
        self._velocity = np.zeros(2)
        self._prev_grey: np.ndarray | None = None
        self._kernel = np.ones((3, 3), np.uint8)

    def reset(self) -> None:
        self.canvas = None

    def _view(self, array: np.ndarray) -> np.ndarray:
        h, w = self._cyl.height, self._cyl.width
        x, y = (int(round(c)) for c in self.offset)
        return array[y:y + h, x:x + w]

    @property
    def background(self) -> np.ndarray | None:
        """The part of the memory the camera looks at now (a view into the canvas, cylinder pixels)."""
        return None if self.canvas is None else self._view(self.canvas)

    def _start(self, rgb: np.ndarray, cyl: np.ndarray | None = None) -> None:
        h, w = rgb.shape[:2]
        if self._cyl is None or (self._cyl.width, self._cyl.height) != (w, h):
            self._cyl = Cylinder(w, h, self.cfg.camera_hfov_deg) if self.cfg.follow_view else Flat(w, h)
        cyl = self._cyl.warp(rgb) if cyl is None else cyl
        mx, my = int(self.cfg.pan_memory_margin * w), int(self.cfg.pan_memory_margin * h)
        self.canvas = np.zeros((h + 2 * my, w + 2 * mx, 3), np.float32)
        self.known = np.zeros(self.canvas.shape[:2], np.uint8)
        self.offset = np.array([mx, my], dtype=float)
        self.foreground = np.zeros((h, w), np.uint8)
        self._fg_cyl = np.zeros((h, w), np.uint8)
        self._shifter = ViewShift(self.cfg.view_min_points)
        self._velocity = np.zeros(2)
        self._prev_grey = ViewShift.grey(cyl)
        self._still_frames = 0
        self._seed(cyl)

    def _seed(self, cyl: np.ndarray) -> None:
        """Pixels of the view seen for the first time take this frame's value."""
        unseen = (self._view(self.known) == 0) & (self._cyl.valid > 0)
        if unseen.any():
            self.background[unseen] = cyl[unseen]
            self._view(self.known)[unseen] = 1

    def _follow_view(self, cyl: np.ndarray) -> bool:
        """Move the view over the canvas by the image shift; False when it would leave the canvas."""
        self.view_shift = (0.0, 0.0)
        if not self.cfg.follow_view:
            return True
        if self._still_frames >= STILL_AFTER and self._still_frames % STILL_CHECK_EVERY:
            # A still view is checked every few frames only: the shift is against the memory, so a pan
            # that starts between two checks is caught whole at the next one (deep pyramid).
            self._still_frames += 1
            return True
        ix, iy = (int(round(c)) for c in self.offset)
        expected = self.offset + self._velocity
        guess = (ix - expected[0], iy - expected[1])
        memory = ViewShift.grey(cv2.convertScaleAbs(self.background))
        grey = ViewShift.grey(cyl)
        # Corners only where both the memory and this frame see the room (not the moving regions, not outside).
        exclude = cv2.bitwise_or(self._fg_cyl, 1 - self._cyl.valid)
        d = self._shifter.shift(memory, grey, exclude, (ix, iy), guess)
        prev, self._prev_grey = self._prev_grey, grey
        if d is not None:
            # The room lies d further right/down than in the memory's view: the view's corner moved by -d.
            new = np.array([ix - d[0], iy - d[1]])
        else:
            # The person hides the room: follow everything that stands still from the last frame instead.
            step = self._shifter.between_frames(prev, grey, self._cyl.valid, tuple(-self._velocity))
            if step is None:  # nothing to tell by: the view stays where it was
                self._velocity[:] = 0.0
                self._still_frames = 0
                return True
            new = self.offset - step
        self._velocity = new - self.offset
        self._still_frames = self._still_frames + 1 if np.hypot(*self._velocity) < STILL_PX else 0
        self.view_shift = (float(-self._velocity[0]), float(-self._velocity[1]))
        self.offset = new
        h, w = self._cyl.height, self._cyl.width
        x, y = (int(round(c)) for c in self.offset)
        if x < 0 or y < 0 or x + w > self.canvas.shape[1] or y + h > self.canvas.shape[0]:
            return False
        self._seed(cyl)
        return True

    def update(self, rgb: np.ndarray) -> Person | None:
        """Compare with the long-term memory, then let the memory learn from this frame."""
        self.person_mask = None
        if self.canvas is None or self.foreground.shape != rgb.shape[:2]:
            self._start(rgb)
            return None
        cyl = self._cyl.warp(rgb)
        if not self._follow_view(cyl):
            return self._relearn(rgb, cyl)
        background = self.background
        self._follow_light(cyl, background)
        diff = cv2.absdiff(cyl, cv2.convertScaleAbs(background))
        r, g, b = cv2.split(diff)
        diff = cv2.max(cv2.max(r, g), b)
        _, fg = cv2.threshold(diff, self.cfg.difference_threshold, 1, cv2.THRESH_BINARY)
        fg &= self._cyl.valid
        fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, self._kernel)   # speckle away
        fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, self._kernel, iterations=2)  # close the body's gaps
        if cv2.countNonZero(fg) > self.cfg.relearn_fraction * fg.size:
            # The whole view changed at once (a jump the shift did not explain, the light switched): start over.
            return self._relearn(rgb, cyl)
        self._fg_cyl = fg
        self._learn(cyl, fg, background)
        self.foreground = self._cyl.unwarp(fg)
        return self._largest(self.foreground)

    def _largest(self, fg: np.ndarray) -> Person | None:
        """The largest region of the foreground, if it is big enough to be a person."""
        n, labels, stats, centroids = cv2.connectedComponentsWithStats(fg, connectivity=8)
        if n <= 1:
            return None
        best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        x, y, w, h, a = (int(v) for v in stats[best])
        if a < self.cfg.min_person_fraction * fg.size:
            return None
        self.person_mask = (labels == best).view(np.uint8)
        cu, cv_ = centroids[best]
        return Person([float(x), float(y), float(w), float(h)], [float(cu) + 0.5, float(cv_) + 0.5], a)

    def _relearn(self, rgb: np.ndarray, cyl: np.ndarray) -> None:
        """Start the memory over from this frame (nothing is reported for it)."""
        self.relearns += 1
        self._start(rgb, cyl)
        return None

    def _follow_light(self, cyl: np.ndarray, background: np.ndarray) -> None:
        """Global gain compensation: scale the memory by the median brightness ratio (a light switched)."""
        if self._light_idx is None or self._light_idx[0] is not self._cyl:
            self._light_idx = (self._cyl, np.flatnonzero(self._cyl.valid[::4, ::4]))
        idx = self._light_idx[1]
        frame_s = cyl[::4, ::4].sum(axis=-1, dtype=np.float32).ravel()[idx] + 1.0
        bg_s = background[::4, ::4].sum(axis=-1).ravel()[idx] + 1.0
        gain = float(np.median(frame_s / bg_s))
        if abs(gain - 1.0) > self.GAIN_DEADBAND:
            background *= gain
            np.minimum(background, 255.0, out=background)

    def _learn(self, cyl: np.ndarray, fg: np.ndarray, background: np.ndarray) -> None:
        """Selective running average: rate ``background_rate`` on background, ``foreground_rate`` on people."""
        cv2.accumulateWeighted(cyl, background, self.cfg.background_rate, mask=(1 - fg) & self._cyl.valid)
        if self.cfg.foreground_rate > 0:
            cv2.accumulateWeighted(cyl, background, self.cfg.foreground_rate, mask=fg)
