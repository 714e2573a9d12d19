"""hubot/motion/head: the head's measured pan and tilt and the base's turn, published from their own thread.

Sensing turns its panorama memory with them (the camera is on the head, the head on the base), so a
bare wall or a blurred frame does not lose the view. The thread only reads the driver's last servo
states and puts with congestion control DROP: a slow subscriber costs a sample, never the command
stream or the e-stop. The base's yaw is integrated from the wheels' measured speeds (odometry).
"""
from __future__ import annotations

import math
import threading
import time
from typing import Callable

import zenoh

from common.messages import HeadPose


class BaseYaw:
    """Yaw of a differential base from its wheel speeds: d(yaw)/dt = r (w_right - w_left) / track."""

    def __init__(self, wheel_radius_m: float, wheel_track_m: float) -> None:
        self.r, self.track = wheel_radius_m, wheel_track_m
        self.yaw_rad = 0.0
        self._last_s: float | None = None

    def step(self, now_s: float, right_rad_s: float | None, left_rad_s: float | None) -> float:
        if self._last_s is not None and right_rad_s is not None and left_rad_s is not None:
            dt = min(now_s - self._last_s, 0.2)  # a stalled thread does not integrate a stale speed for long
            self.yaw_rad += self.r * (right_rad_s - left_rad_s) / self.track * dt
            self.yaw_rad = math.remainder(self.yaw_rad, 2.0 * math.pi)
        self._last_s = now_s
        return self.yaw_rad


class HeadPosePublisher:
    """Every 1/``rate_hz`` s, the driver's head pose (when both head servos have reported) and the base yaw."""

    def __init__(self, session: zenoh.Session, key: str, pose: Callable[[float], tuple[float, float, float] | None],
                 wheels: Callable[[], dict[str, float | None]], odometry: BaseYaw, rate_hz: float) -> None:
        self._pose, self._wheels, self._odometry, self._period_s = pose, wheels, odometry, 1.0 / rate_hz
        self._pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.DROP)
        self._stop = threading.Event()
        self.published = 0
        self._thread = threading.Thread(target=self._run, name="head-pose", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self._period_s):
            now = time.monotonic()
            speeds = self._wheels()
            yaw = self._odometry.step(now, speeds.get("r_wheel"), speeds.get("l_wheel"))
            pose = self._pose(now)
            if pose is None:
                continue
            pan, tilt, age_s = pose
            self._pub.put(HeadPose(pan_rad=pan, tilt_rad=tilt, base_yaw_rad=round(yaw, 5),
                                   age_s=round(min(age_s, 60.0), 4)).encode())
            self.published += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._pub.undeclare()
