"""The simulated person's gestures: paths of the gloved hand in the person's hand plane.

Coordinates are ``x, y`` in [-1, 1]: +x to the person's right, +y up, as the person
sees their own hand plane (so ``circle_cw`` is clockwise to the person). A path is an
array of shape (n, 2), one row per camera frame. Users add gestures as CSV files.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from common.errors import HubotError

TAU = 2.0 * np.pi


class GestureError(HubotError):
    """A gesture name is unknown or a gesture CSV file is malformed."""


def _polyline(vertices: list[tuple[float, float]]) -> Callable[[np.ndarray], np.ndarray]:
    """A closed polygon traversed at constant speed as phase goes 0 -> 1."""
    pts = np.array(vertices + [vertices[0]], dtype=float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()

    def path(s: np.ndarray) -> np.ndarray:
        s = np.mod(s, 1.0)
        return np.stack([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])], axis=-1)

    return path


#: Each shape maps phase s in [0, 1) to hand positions (..., 2).
SHAPES: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "circle_cw": lambda s: np.stack([np.sin(TAU * s), np.cos(TAU * s)], axis=-1),
    "circle_ccw": lambda s: np.stack([-np.sin(TAU * s), np.cos(TAU * s)], axis=-1),
    "wave": lambda s: np.stack([np.sin(2 * TAU * s), 0.15 * np.cos(4 * TAU * s)], axis=-1),
    "up_down": lambda s: np.stack([0.1 * np.sin(TAU * s), np.sin(2 * TAU * s)], axis=-1),
    "figure_eight": lambda s: np.stack([np.sin(TAU * s), 0.6 * np.sin(2 * TAU * s)], axis=-1),
    "triangle": _polyline([(0.0, 1.0), (0.87, -0.5), (-0.87, -0.5)]),
    "square": _polyline([(-0.8, 0.8), (0.8, 0.8), (0.8, -0.8), (-0.8, -0.8)]),
}

GESTURE_NAMES: tuple[str, ...] = tuple(SHAPES)


@dataclass(frozen=True)
class Variation:
    """How much repetitions of a gesture may differ (fractions; offsets in plane units)."""

    speed: float = 0.2
    size: float = 0.2
    offset: float = 0.1
    start_phase: bool = False


def generate(name: str, *, duration_s: float = 2.5, rate_hz: float = 30.0, size: float = 1.0,
             offset: tuple[float, float] = (0.0, 0.0), start_phase: float = 0.0) -> np.ndarray:
    """One repetition of a library gesture sampled at ``rate_hz``: array (n, 2)."""
    if name not in SHAPES:
        raise GestureError(f"unknown gesture {name!r}; known: {', '.join(GESTURE_NAMES)}")
    n = max(2, int(round(duration_s * rate_hz)))
    s = start_phase + np.arange(n) / n
    return SHAPES[name](s) * size + np.asarray(offset, dtype=float)


def varied(name: str, rng: np.random.Generator, variation: Variation = Variation(), *,
           duration_s: float = 2.5, rate_hz: float = 30.0) -> np.ndarray:
    """A repetition with seeded variation of speed, size, position (and start phase if asked)."""
    speed = 1.0 + rng.uniform(-variation.speed, variation.speed)
    size = 0.75 * (1.0 + rng.uniform(-variation.size, variation.size))
    offset = tuple(rng.uniform(-variation.offset, variation.offset, size=2))
    phase = float(rng.uniform(0.0, 1.0)) if variation.start_phase else 0.0
    return generate(name, duration_s=duration_s / speed, rate_hz=rate_hz, size=size,
                    offset=offset, start_phase=phase)


def load_csv(path: str | Path, *, rate_hz: float = 30.0) -> np.ndarray:
    """Read a user's gesture: columns ``x,y`` (one row per frame) or ``t,x,y`` (resampled to ``rate_hz``)."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as err:
        raise GestureError(f"gesture file {path}: cannot be read ({err})") from None
    if not rows or not {"x", "y"} <= set(rows[0]):
        raise GestureError(f"gesture file {path}: needs a header with columns x,y (and optionally t)")
    has_t = "t" in rows[0]
    try:
        data = np.array([[float(r["t"]) if has_t else i, float(r["x"]), float(r["y"])] for i, r in enumerate(rows)])
    except (TypeError, ValueError) as err:
        raise GestureError(f"gesture file {path}: a value is not a number ({err})") from None
    if len(data) < 2 or not np.all(np.isfinite(data)):
        raise GestureError(f"gesture file {path}: needs at least 2 finite rows")
    if np.any(np.abs(data[:, 1:]) > 1.0):
        raise GestureError(f"gesture file {path}: x and y must lie in [-1, 1]")
    if not has_t:
        return data[:, 1:]
    t = data[:, 0]
    if np.any(np.diff(t) <= 0):
        raise GestureError(f"gesture file {path}: t must increase strictly")
    ts = np.arange(t[0], t[-1] + 1e-9, 1.0 / rate_hz)
    return np.stack([np.interp(ts, t, data[:, 1]), np.interp(ts, t, data[:, 2])], axis=-1)
