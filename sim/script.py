"""What the simulated person does over time: walk in, then gestures (seeded variation) with pauses between.

Hand positions are 3-D points relative to where the person stands (x towards the robot is -x).
The timeline is built lazily and cycles through the gesture list for as long as the sim runs.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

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
    """One stretch of the timeline: the hand moves along ``points`` (n, 3) from t0_s to t1_s."""

    t0_s: float
    t1_s: float
    points: np.ndarray
    kind: str  # walk, raise, gesture, blend, lower, pause
    gesture: str | None = None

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
        walk_s = abs(cfg.person_start_side_m) / cfg.person_walk_speed_m_s
        self.walk_s = walk_s
        self.segments = [Segment(0.0, walk_s, np.array([REST, REST]), "walk")]
        self.next_gesture = 0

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
        out.append(Segment(out[-1].t1_s, out[-1].t1_s + max(self.cfg.pause_s, 1e-3), np.array([REST, REST]), "pause"))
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

    def person_side_m(self, t_s: float) -> float:
        """The person's sideways position (world y): walks from the start side to 0, then stays."""
        start = self.cfg.person_start_side_m
        if t_s >= self.walk_s:
            return 0.0
        return start + np.sign(-start) * self.cfg.person_walk_speed_m_s * t_s
