"""A process-free head world for the search and servo tests: fake clock, limiter-driven head, pinhole camera.

The head follows the arbiter through the real JointLimiter at the command rate; a camera at
``rate_hz`` sees a person (a point at a world bearing) from the head pose at the frame's time
and delivers the observation ``latency_s`` later, as sensing would. Frames taken while the
head moves report no person (sensing is blind then).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from common.camera import CameraModel
from common.joints import JOINTS, WHEELS
from common.messages import HumanObservation
from motion_cpu.actuation.arbiter import Arbiter
from motion_cpu.actuation.limiter import JointLimiter
from motion_cpu.behaviour.base import BehaviourContext

WIDTH, HEIGHT, HFOV_DEG = 160, 120, 60.0
#: The base's wheels as in [search] (and sim/urdf/hubot.urdf): yaw rate = (r - l) * radius / track.
WHEEL_RADIUS_M, WHEEL_TRACK_M = 0.06, 0.34
FOCAL_PX = (WIDTH / 2) / math.tan(math.radians(HFOV_DEG) / 2)  # worked out here, not taken from the model under test
#: The camera the servo and the search are given: the same lens and size as this world's.
CAMERA = CameraModel(HFOV_DEG, WIDTH, HEIGHT)


def project(point: np.ndarray, pan: float, tilt: float) -> tuple[float, float, float]:
    """Pixel (u, v) and depth of a point (head base frame: x forward, y left, z up) seen at (pan, tilt)."""
    cp, sp, ct, st = math.cos(pan), math.sin(pan), math.cos(tilt), math.sin(tilt)
    rz = np.array([[cp, -sp, 0], [sp, cp, 0], [0, 0, 1]])
    ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
    x, y, z = (rz @ ry).T @ point
    return WIDTH / 2 - FOCAL_PX * y / x, HEIGHT / 2 - FOCAL_PX * z / x, x


def bearing_point(azimuth_rad: float, elevation_rad: float = 0.0, distance_m: float = 1.5) -> np.ndarray:
    """A point at this bearing (+ azimuth to the robot's left, + elevation up)."""
    return distance_m * np.array([math.cos(elevation_rad) * math.cos(azimuth_rad),
                                  math.cos(elevation_rad) * math.sin(azimuth_rad), math.sin(elevation_rad)])


@dataclass
class HeadWorld:
    """Steps time; ``person(t)`` gives the person's point or None (absent)."""

    person: Callable[[float], np.ndarray | None] = lambda t: None
    latency_s: float = 0.04
    rate_hz: float = 30.0
    command_rate_hz: float = 100.0
    blind_while_moving: bool = True
    #: The detected box never changes (a memory artefact, or a person who does not move at all).
    frozen_box: bool = False
    t_s: float = 0.0
    events: list[tuple[str, dict]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.arbiter = Arbiter()
        self.limiter = JointLimiter(JOINTS + WHEELS, 1.0 / self.command_rate_hz)
        self.pose = {"head_pan": 0.0, "head_tilt": 0.0}
        self.base_yaw = 0.0  # rad, + counter-clockwise: the wheels' commanded speeds integrated
        self.wheels: list[tuple[float, float, float]] = []   # (t, r_wheel, l_wheel) commanded
        self.head_log: list[tuple[float, float, float]] = []  # (t, pan, tilt) commanded = measured here
        self._pending: deque[tuple[float, HumanObservation]] = deque()
        self._next_frame_s = 0.0
        self._frame = 0
        self._prev_pose = dict(self.pose)
        self.ctx = BehaviourContext(arbiter=self.arbiter, measured=lambda: dict(self.pose),
                                    emit=lambda event, **kw: self.events.append((event, kw)), clock=lambda: self.t_s)

    def event_names(self) -> list[str]:
        return [e for e, _ in self.events]

    def observe(self, t_s: float) -> HumanObservation:
        """What sensing reports for a frame taken now."""
        point = self.person(t_s)
        moving = any(abs(self.pose[k] - self._prev_pose[k]) > 1e-4 for k in self.pose)
        if point is None or (moving and self.blind_while_moving):
            return HumanObservation(frame=self._frame, stamp=t_s, detected=False)
        u, v, depth = project(point, self.pose["head_pan"] + self.base_yaw, self.pose["head_tilt"])
        if depth <= 0 or not (0 <= u < WIDTH and 0 <= v < HEIGHT):
            return HumanObservation(frame=self._frame, stamp=t_s, detected=False)
        arm_px = 0.0 if self.frozen_box else 6.0 * math.sin(2 * math.pi * 0.5 * t_s)  # a gesturing arm
        return HumanObservation(frame=self._frame, stamp=t_s, detected=True,
                                bbox=[u - 10, v - 30, 20 + arm_px, 60], centroid=[float(u), float(v)])

    def run(self, duration_s: float, on_human: Callable[[HumanObservation], None],
            tick: Callable[[float], object] | None = None, until: Callable[[object], bool] | None = None) -> object:
        """Advance ``duration_s``: command periods, frames, deliveries, ticks; stop early when ``until(tick())``."""
        dt = 1.0 / self.command_rate_hz
        end = self.t_s + duration_s
        result = None
        while self.t_s < end - 1e-9:
            self._prev_pose = dict(self.pose)
            cmd = self.limiter.step(self.arbiter(self.t_s))
            self.pose = {"head_pan": cmd["head_pan"], "head_tilt": cmd["head_tilt"]}
            self.wheels.append((self.t_s, cmd["r_wheel"], cmd["l_wheel"]))
            self.base_yaw += (cmd["r_wheel"] - cmd["l_wheel"]) * WHEEL_RADIUS_M / WHEEL_TRACK_M * dt
            self.head_log.append((self.t_s, cmd["head_pan"], cmd["head_tilt"]))
            self.t_s += dt
            if self.t_s >= self._next_frame_s:
                self._pending.append((self.t_s + self.latency_s, self.observe(self.t_s)))
                self._frame += 1
                self._next_frame_s += 1.0 / self.rate_hz
            while self._pending and self._pending[0][0] <= self.t_s:
                on_human(self._pending.popleft()[1])
            if tick is not None:
                result = tick(self.t_s)
                if until is not None and until(result):
                    return result
        return result
