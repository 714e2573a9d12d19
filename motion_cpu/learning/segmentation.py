"""Cut the stream of hand observations (``hubot/sensing/hand``) into gestures.

A gesture starts when the hand starts moving and ends when it has rested, or been out of
view, for ``rest_s``; one that is too short or too small is dropped. A stream joined while
the hand is already moving (a restarted process, a resumed feed) waits for the hand to rest,
or to be out of view, for ``rest_s`` first, so a gesture is never cut in from its middle. Pure: the caller feeds
observations (with their own timestamps) and gets finished gestures back. Once the hand comes
to rest, ``take_candidate()`` gives the gesture that will end if it stays at rest, so a caller
can start on it early (interaction recognises it while the segmenter waits out ``rest_s``).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from common.config.learning import SegmentationConfig
from common.messages import HandSample

_EPS_S = 1e-9  # frame times like n / 30 are not exact in binary


@dataclass(frozen=True)
class Gesture:
    """A finished gesture: the hand path in pixels and the times of its samples."""

    path_uv: np.ndarray       # (n, 2)
    timestamps_s: np.ndarray  # (n,)
    first_frame: int
    last_frame: int

    @property
    def duration_s(self) -> float:
        return float(self.timestamps_s[-1] - self.timestamps_s[0])


@dataclass
class SegmenterStats:
    """Counts a process can publish: gestures emitted and dropped (by reason)."""

    emitted: int = 0
    too_short: int = 0
    too_small: int = 0
    out_of_order: int = 0
    restarts: int = 0
    joined_mid_motion: int = 0


class GestureSegmenter:
    """Feed observations in time order with :meth:`feed`; it returns a :class:`Gesture` when one ends."""

    def __init__(self, config: SegmentationConfig = SegmentationConfig()):
        self.config = config
        self.stats = SegmenterStats()
        self._recent: deque[HandSample] = deque()  # found observations within the speed window
        self._samples: list[HandSample] = []      # the gesture in progress
        self._last_motion_s: float | None = None
        self._last_t: float | None = None
        self._armed = False  # seen the hand at rest or out of view since the stream began
        self._skipping = False  # unarmed and the hand seen moving: a gesture joined mid-way
        self._unseen_since: float | None = None  # since when the hand has been out of view
        self._slow_since: float | None = None    # since when an unarmed stream has seen the hand slow
        self._still = False                 # the newest sample shows the hand at rest or out of view
        self._offered_s: float | None = None  # the last motion whose candidate take_candidate() gave

    @property
    def active(self) -> bool:
        """True while a gesture is in progress."""
        return bool(self._samples)

    def _speed_px_s(self, obs: HandSample) -> float:
        """Hand speed over the last ``speed_window_s`` (robust to frame-to-frame pixel noise)."""
        self._recent.append(obs)
        window = self.config.speed_window_s
        while len(self._recent) > 2 and obs.stamp - self._recent[1].stamp >= window:
            self._recent.popleft()  # keep the newest sample that is at least a window old
        first = self._recent[0]
        dt = obs.stamp - first.stamp
        return float(np.hypot(obs.u - first.u, obs.v - first.v) / dt) if dt > 0 else 0.0

    def feed(self, obs: HandSample) -> Gesture | None:
        """Take one observation; return the gesture that it ends, if any."""
        cfg = self.config
        if self._last_t is not None and obs.stamp <= self._last_t:
            if self._last_t - obs.stamp < cfg.restart_jump_s:
                self.stats.out_of_order += 1
                return None
            # Time jumped far back: the source restarted (a new sim, a replayed file): a new stream.
            self.stats.restarts += 1
            self._samples, self._last_motion_s = [], None
            self._recent.clear()
            self._armed, self._skipping = False, False
        self._last_t = obs.stamp
        if not obs.found or not (np.isfinite(obs.u) and np.isfinite(obs.v)):
            self._recent.clear()
            self._slow_since = None
            if self._unseen_since is None:
                self._unseen_since = obs.stamp
            if obs.stamp - self._unseen_since >= cfg.rest_s - _EPS_S:
                self._armed, self._skipping = True, False  # out of view a while: the next motion is a start
            if self._samples and obs.stamp - self._last_motion_s >= cfg.rest_s:
                return self._finish()
            self._still = True
            return None
        self._unseen_since = None
        moving = self._speed_px_s(obs) >= cfg.move_speed_px_s
        self._still = not moving
        if not self._samples:
            if not self._armed:
                self._arm_if_resting(obs, moving)
            elif moving:
                # The gesture starts where the hand was a window ago (the start of the motion).
                self._samples = list(self._recent)
                self._last_motion_s = obs.stamp
            return None
        self._samples.append(obs)
        if moving:
            self._last_motion_s = obs.stamp
        if obs.stamp - self._last_motion_s >= cfg.rest_s - _EPS_S:
            return self._finish()
        if obs.stamp - self._samples[0].stamp >= cfg.max_duration_s - _EPS_S:
            return self._finish(cut=True)
        return None

    def _arm_if_resting(self, obs: HandSample, moving: bool) -> None:
        """Arm once the hand has rested for ``rest_s`` (what ends a gesture); count a mid-motion join."""
        if moving:
            self._slow_since = None
            if not self._skipping:
                self.stats.joined_mid_motion += 1
                self._skipping = True
            return
        if obs.stamp - self._recent[0].stamp < self.config.speed_window_s - _EPS_S:
            return  # too few samples yet to tell the speed
        if self._slow_since is None:
            self._slow_since = self._recent[0].stamp  # slow over the whole window: since its start
        if obs.stamp - self._slow_since >= self.config.rest_s - _EPS_S:
            self._armed, self._skipping = True, False

    def take_candidate(self) -> Gesture | None:
        """Once, when the hand has just come to rest: the gesture that ends if it stays so (None if it would be dropped)."""
        if not (self._samples and self._still) or self._offered_s == self._last_motion_s:
            return None
        self._offered_s = self._last_motion_s
        return self._gesture_until(self._last_motion_s, count=False)

    def flush(self) -> Gesture | None:
        """End the stream: finish a gesture in progress (if it qualifies)."""
        return self._finish() if self._samples else None

    def _finish(self, cut: bool = False) -> Gesture | None:
        """Close the gesture in progress: drop the resting tail, then check duration and size."""
        gesture = self._gesture_until(self._samples[-1].stamp if cut else self._last_motion_s, count=True)
        self._samples = []
        self._recent.clear()
        return gesture

    def _gesture_until(self, end_s: float, count: bool) -> Gesture | None:
        """The gesture in progress up to ``end_s`` if it is long and large enough (``count``: in the stats)."""
        cfg = self.config
        samples = [s for s in self._samples if s.stamp <= end_s]
        path = np.array([[s.u, s.v] for s in samples])
        times = np.array([s.stamp for s in samples])
        if len(samples) < 2 or times[-1] - times[0] < cfg.min_duration_s:
            self.stats.too_short += count
            return None
        if np.linalg.norm(path.max(axis=0) - path.min(axis=0)) < cfg.min_extent_px:
            self.stats.too_small += count
            return None
        self.stats.emitted += count
        return Gesture(path_uv=path, timestamps_s=times, first_frame=samples[0].frame, last_frame=samples[-1].frame)
