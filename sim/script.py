"""What the simulated person does over time: enter, walk to a spot, then gestures (seeded variation)
with pauses between, stepping to a new place between gestures if asked.

Hand positions are 3-D points in the person's frame (x away from the robot, y the person's right);
where the person stands (world x, y) is part of each segment. The timeline is built lazily and
cycles through the gesture list for as long as the sim runs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from common.config.sim import SimConfig
from sim.gesture_library import Variation, load_csv, varied

TRANSITION_S = 0.35  # hand from behind the back to the gesture's first point (and back)
BLEND_S = 0.15       # between two repetitions
#: The hand behind the back, hidden by the torso (person frame: +x away from the robot, +y person's right).
REST = np.array([0.2, 0.12, 1.05])
PLANE_X = -0.35      # the hand plane, in front of the chest
PLANE_CENTRE = (0.15, 0.90)  # (y, z) of gesture (0, 0): in front of the right shoulder


@dataclass
class Segment:
    """One stretch of the timeline: the hand moves along ``points`` (n, 3) from t0_s to t1_s,
    the person's feet from ``base0`` to ``base1`` (world x, y in m; None: the same place as before)."""

    t0_s: float
    t1_s: float
    points: np.ndarray
    kind: str  # absent, walk, raise, gesture, blend, lower, step, pause
    gesture: str | None = None
    base0: np.ndarray | None = None
    base1: np.ndarray | None = None

    def base_at(self, t_s: float) -> np.ndarray:
        """Where the person stands at ``t_s`` (straight line from base0 to base1)."""
        s = float(np.clip((t_s - self.t0_s) / max(self.t1_s - self.t0_s, 1e-9), 0.0, 1.0))
        return self.base0 * (1 - s) + self.base1 * s

    def at(self, t_s: float) -> np.ndarray:
        s = (t_s - self.t0_s) / max(self.t1_s - self.t0_s, 1e-9)
        idx = np.clip(s, 0.0, 1.0) * (len(self.points) - 1)
        i = int(min(idx, len(self.points) - 2))
        f = idx - i
        return self.points[i] * (1 - f) + self.points[i + 1] * f

    def phase(self, t_s: float) -> float:
        return float(np.clip((t_s - self.t0_s) / max(self.t1_s - self.t0_s, 1e-9), 0.0, 0.999999))


def vary_csv(path: np.ndarray, rng: np.random.Generator, variation: Variation) -> np.ndarray:
    """Seeded speed, size and offset variation of a user's gesture path (n, 2)."""
    speed = 1.0 + rng.uniform(-variation.speed, variation.speed)
    size = 1.0 + rng.uniform(-variation.size, variation.size)
    offset = rng.uniform(-variation.offset, variation.offset, size=2)
    n = max(2, int(round(len(path) / speed)))
    s = np.linspace(0, len(path) - 1, n)
    base = np.arange(len(path))
    out = np.stack([np.interp(s, base, path[:, 0]), np.interp(s, base, path[:, 1])], axis=1)
    return np.clip(out * size + offset, -1.0, 1.0)


class Script:
    """The person's timeline; ``segment(t)`` is what happens at sim time t."""

    def __init__(self, cfg: SimConfig) -> None:
        self.cfg = cfg
        self.rng = np.random.default_rng(cfg.seed)
        self.rate_hz = cfg.camera_rate_hz
        self.csv = {Path(c).stem: load_csv(c, rate_hz=self.rate_hz) for c in cfg.gesture_csv}
        self.names = list(cfg.gestures) + list(self.csv)
        # The path has its own random stream, so the gestures' variation is the same with or without it.
        self.path_rng = np.random.default_rng([cfg.seed, 1])
        self.start_xy, self.spot_xy = self._entry()
        t0 = cfg.person_enter_s
        walk_s = float(np.linalg.norm(self.spot_xy - self.start_xy)) / cfg.person_walk_speed_m_s
        self.walk_s = walk_s
        self.segments = [Segment(t0, t0 + walk_s, np.array([REST, REST]), "walk", None, self.start_xy, self.spot_xy)]
        if t0 > 0:
            self.segments.insert(0, Segment(0.0, t0, np.array([REST, REST]), "absent", None, self.start_xy, self.start_xy))
        #: When the person first stands still at their spot (s): the walk-in's end.
        self.stop_s = t0 + walk_s
        #: Optional ``sway(s) -> (dx, dy)`` m added to where the person stands, ``s`` seconds after ``stop_s``
        #: (0 at s = 0): the person walks about while drawing (``sim/scenes.py``); off once they leave.
        self.sway: Callable[[float], np.ndarray] | None = None
        self.leave_s = math.inf  # when the person sets off to leave (``leave``)
        self.next_gesture = 0

    def _entry(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the person appears and the spot in front of the robot they walk to (world x, y)."""
        cfg = self.cfg
        if not cfg.person_seeded_path:
            return (np.array([cfg.person_distance_m, cfg.person_start_side_m]),
                    np.array([cfg.person_distance_m, 0.0]))
        rng = self.path_rng
        bearing = np.radians(rng.uniform(*cfg.person_bearing_range_deg))
        distance = rng.uniform(*cfg.person_distance_range_m)
        spot = distance * np.array([np.cos(bearing), np.sin(bearing)])
        side = 1.0 if rng.uniform() < 0.5 else -1.0
        start = np.array([spot[0], side * rng.uniform(*cfg.person_start_range_m)])
        return start, spot

    def _step_target(self, here: np.ndarray) -> np.ndarray:
        """A seeded sideways step from ``here`` that keeps the person within the bearing and distance ranges."""
        cfg = self.cfg
        rng = self.path_rng
        length = rng.uniform(0.4, 1.0) * cfg.person_step_max_m
        lo, hi = np.radians(cfg.person_bearing_range_deg) if cfg.person_seeded_path else (-0.5, 0.5)
        for _ in range(8):
            direction = 1.0 if rng.uniform() < 0.5 else -1.0
            there = here + np.array([rng.uniform(-0.3, 0.3) * length, direction * length])
            bearing, distance = np.arctan2(there[1], there[0]), float(np.hypot(*there))
            if lo <= bearing <= hi and 0.8 <= distance <= 4.0:
                return there
        return here
    def to_3d(self, plane_xy: np.ndarray) -> np.ndarray:
        """Gesture-plane points ([-1, 1], +x person's right, +y up) to person-frame metres."""
        half = self.cfg.hand_plane_half_m
        pts = np.empty((len(plane_xy), 3))
        pts[:, 0] = PLANE_X
        pts[:, 1] = PLANE_CENTRE[0] + plane_xy[:, 0] * half
        pts[:, 2] = PLANE_CENTRE[1] + plane_xy[:, 1] * half
        return pts

    def _path(self, name: str) -> np.ndarray:
        if name in self.csv:
            return vary_csv(self.csv[name], self.rng, Variation())
        return varied(name, self.rng, duration_s=self.cfg.gesture_duration_s, rate_hz=self.rate_hz)

    def _extend(self) -> None:
        """Append one gesture block: raise, repetitions (with blends), lower, pause."""
        name = self.names[self.next_gesture % len(self.names)]
        self.next_gesture += 1
        t = self.segments[-1].t1_s
        reps = [self.to_3d(self._path(name)) for _ in range(self.cfg.gesture_repetitions)]
        out = [Segment(t, t + TRANSITION_S, np.array([REST, reps[0][0]]), "raise", name)]
        for k, pts in enumerate(reps):
            if k:
                out.append(Segment(out[-1].t1_s, out[-1].t1_s + BLEND_S, np.array([reps[k - 1][-1], pts[0]]), "blend", name))
            t0 = out[-1].t1_s
            out.append(Segment(t0, t0 + (len(pts) - 1) / self.rate_hz, pts, "gesture", name))
        t0 = out[-1].t1_s
        out.append(Segment(t0, t0 + TRANSITION_S, np.array([reps[-1][-1], REST]), "lower", name))
        here = self.segments[-1].base1
        for seg in out:
            seg.base0 = seg.base1 = here
        if self.cfg.person_step_max_m > 0:
            there = self._step_target(here)
            t0 = out[-1].t1_s
            step_s = float(np.linalg.norm(there - here)) / self.cfg.person_walk_speed_m_s
            out.append(Segment(t0, t0 + step_s, np.array([REST, REST]), "step", None, here, there))
            here = there
        out.append(Segment(out[-1].t1_s, out[-1].t1_s + max(self.cfg.pause_s, 1e-3), np.array([REST, REST]), "pause",
                           None, here, here))
        self.segments.extend(out)

    def segment(self, t_s: float) -> Segment:
        while self.segments[-1].t1_s <= t_s:
            self._extend()
        # Segments are sorted; old ones are kept so a replay of earlier times stays exact.
        lo, hi = 0, len(self.segments) - 1
        while lo < hi:
            mid = (lo + hi) // 2
            if self.segments[mid].t1_s <= t_s:
                lo = mid + 1
            else:
                hi = mid
        return self.segments[lo]

    def person_xy(self, t_s: float) -> np.ndarray:
        """Where the person stands at ``t_s`` (world x, y in m)."""
        xy = self.segment(t_s).base_at(t_s)
        if self.sway is not None and self.stop_s <= t_s < self.leave_s:
            xy = xy + np.asarray(self.sway(t_s - self.stop_s), dtype=float)
        return xy

    def moving(self, t_s: float) -> bool:
        """True while the person's feet move (walking in, stepping, swaying, leaving)."""
        if self.segment(t_s).kind in ("walk", "step"):
            return True
        if self.sway is None or not self.stop_s <= t_s < self.leave_s:
            return False
        s = t_s - self.stop_s
        return float(np.linalg.norm(np.subtract(self.sway(s + 0.05), self.sway(s - 0.05)))) > 0.002

    def leave(self, after_s: float, to_xy: tuple[float, float]) -> float:
        """At the first pause from ``after_s`` on (the hand is down), the person walks to ``to_xy`` (world x, y m;
        out of view) and is gone for good. Returns when they set off (s)."""
        t = after_s
        while (seg := self.segment(t)).kind != "pause" or seg.t0_s < after_s:
            t = seg.t1_s + 1e-6
        here = self.person_xy(seg.t0_s)
        self.leave_s = seg.t0_s
        there = np.asarray(to_xy, dtype=float)
        walk_s = float(np.linalg.norm(there - here)) / self.cfg.person_walk_speed_m_s
        del self.segments[self.segments.index(seg):]
        rest = np.array([REST, REST])
        self.segments += [Segment(self.leave_s, self.leave_s + walk_s, rest, "walk", None, here, there),
                          Segment(self.leave_s + walk_s, math.inf, rest, "absent", None, there, there)]
        return self.leave_s
