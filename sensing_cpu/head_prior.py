"""The head's measured pose from hubot/motion/head, kept for a moment and looked up by arrival time.

Human search turns its panorama memory with it: where the image alone cannot tell (a bare wall,
blur, the person filling the view) the servos still can. The poses come at about 50 Hz, so a
frame often arrives before the pose of its moment: while the head turns, the look-up waits a
moment for it (``for_frame(..., wait_s)``), and past the newest pose it extrapolates. Pan + left
is the azimuth - right in image terms (base yaw added); tilt + down is the elevation. An azimuth
that wraps past +-pi with the base's yaw is unwrapped against the pose before it.
"""
from __future__ import annotations

import bisect
import math
import threading
import time
from collections import deque

from common.messages import HeadPose

#: Poses older than this are gone; a look-up with nothing this recent returns None (s).
KEEP_S = 1.0
STALE_S = 0.25
#: A look-up past the newest pose carries its last velocity on for at most this long (s).
EXTRAPOLATE_S = 0.05
#: The head turns when its last two poses differ by more than this (rad): only then a look-up waits.
TURNING_RAD = 1e-4
#: While the head turns, a frame waits up to this many pose periods for the pose after its moment.
WAIT_PERIODS = 2.0


def pose_wait_s(rate_hz: float) -> float:
    """How long a frame may wait for the pose after its moment, with poses at ``rate_hz`` (0: none)."""
    return WAIT_PERIODS / rate_hz if rate_hz > 0 else 0.0


class HeadPrior:
    """Thread-safe history of (arrival time, azimuth, elevation); ``at(t)`` interpolates."""

    def __init__(self, lag_s: float, clock=time.monotonic) -> None:
        self.lag_s, self._clock = lag_s, clock
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)  # notified on every pose
        self._poses: deque[tuple[float, float, float]] = deque()
        self.received = 0
        self._last_azimuth: float | None = None

    def add(self, pose: HeadPose) -> None:
        """One pose as it arrives (its age is taken off its arrival time)."""
        t = self._clock() - pose.age_s
        with self._lock:
            if self._poses and t < self._poses[-1][0]:
                return  # out of order: the newer one stands
            azimuth = -(pose.pan_rad + pose.base_yaw_rad)
            if self._last_azimuth is not None:
                azimuth = self._last_azimuth + math.remainder(azimuth - self._last_azimuth, 2.0 * math.pi)
            self._last_azimuth = azimuth
            # The camera's azimuth in the room: head pan on top of the base's turn (both + left).
            self._poses.append((t, azimuth, pose.tilt_rad))
            while self._poses and self._poses[0][0] < t - KEEP_S:
                self._poses.popleft()
            self.received += 1
            self._arrived.notify_all()

    def for_frame(self, arrived_s: float, wait_s: float = 0.0) -> tuple[float, float] | None:
        """Where the camera looked when a frame that came in at ``arrived_s`` was taken (``lag_s`` before).

        While the head turns and the pose of that moment has not come yet, wait up to ``wait_s`` for it
        (at 2 rad/s the 20 ms between two poses is 0.04 rad, some 6 px at 160x120).
        """
        t = arrived_s - self.lag_s
        if wait_s > 0.0:
            with self._arrived:
                self._arrived.wait_for(lambda: not self._waiting_for(t), timeout=wait_s)
        return self.at(t)

    def _waiting_for(self, t: float) -> bool:
        """The pose of ``t`` is still to come: the head turns and its newest pose is recent but older than ``t``."""
        if len(self._poses) < 2:
            return False
        (_, a0, e0), (t1, a1, e1) = self._poses[-2], self._poses[-1]
        return t1 < t < t1 + STALE_S and max(abs(a1 - a0), abs(e1 - e0)) > TURNING_RAD

    def at(self, t: float) -> tuple[float, float] | None:
        """The pose at ``t``: interpolated, or past the newest one extrapolated for up to ``EXTRAPOLATE_S``."""
        with self._lock:
            poses = list(self._poses)
        if not poses or t - poses[-1][0] > STALE_S:
            return None
        times = [p[0] for p in poses]
        i = bisect.bisect_left(times, t)
        if i == 0:
            return poses[0][1], poses[0][2]
        if i >= len(poses):
            if len(poses) < 2:
                return poses[-1][1], poses[-1][2]
            (t0, a0, e0), (t1, a1, e1) = poses[-2], poses[-1]
            ahead = min(t - t1, EXTRAPOLATE_S) / (t1 - t0) if t1 > t0 else 0.0
            return a1 + ahead * (a1 - a0), e1 + ahead * (e1 - e0)
        (t0, a0, e0), (t1, a1, e1) = poses[i - 1], poses[i]
        w = (t - t0) / (t1 - t0) if t1 > t0 else 1.0
        return a0 + w * (a1 - a0), e0 + w * (e1 - e0)
