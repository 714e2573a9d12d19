"""The held-out recognition set: digits and letters the project is never tuned on.

None of these shapes is in the sim's gesture library or in the development set
(``evaluation.synthetic_gestures.DEV_SHAPES``). Each is the path a hand takes writing the
character in the air, as the person sees it (x right, y up): strokes joined by the hand's
moves between them. Repetitions vary as ``HandVariation`` says (speed profile +-50 % within
a gesture, size, place, start point on closed shapes, pixel noise and shape jitter) and come
in shuffled order, as the robot meets them.
"""
from __future__ import annotations

import numpy as np

from evaluation.synthetic_gestures import Shape, arc, strokes

HELDOUT_SHAPES: dict[str, Shape] = {
    # Closed: the person may start anywhere along them.
    "0": (arc(0, 0, 0.6, 1.0, 90, 450, 40), True),                       # counter-clockwise from the top
    "8": (np.stack([0.55 * np.sin(2 * np.linspace(0, 2 * np.pi, 80, endpoint=False)),
                    np.cos(np.linspace(0, 2 * np.pi, 80, endpoint=False))], axis=-1), True),
    # Open: they start where one starts writing them.
    "1": (strokes([(-0.4, 0.6), (0.0, 1.0), (0.0, -1.0)]), False),
    "2": (strokes(arc(0, 0.45, 0.6, 0.55, 160, -30, 20), [(-0.6, -1.0), (0.6, -1.0)]), False),
    "3": (strokes(arc(0, 0.5, 0.6, 0.5, 150, -90, 20), arc(0, -0.5, 0.6, 0.5, 90, -150, 20)), False),
    "4": (strokes([(0.3, 1.0), (-0.7, -0.3), (0.7, -0.3), (0.3, 0.5), (0.3, -1.0)]), False),
    "5": (strokes([(0.6, 1.0), (-0.5, 1.0), (-0.55, 0.1)], arc(0, -0.4, 0.6, 0.55, 120, -150, 20)), False),
    "6": (strokes(arc(0, 0.1, 0.6, 0.9, 60, 180, 12), arc(0, -0.45, 0.6, 0.55, 180, 540, 28)), False),
    "7": (strokes([(-0.6, 1.0), (0.6, 1.0), (-0.2, -1.0)]), False),
    "9": (strokes(arc(0, 0.45, 0.55, 0.55, 0, 360, 28), [(0.55, -1.0)]), False),
    "A": (strokes([(-0.7, -1.0), (0.0, 1.0), (0.7, -1.0), (-0.35, 0.0), (0.35, 0.0)]), False),
    "M": (strokes([(-0.7, -1.0), (-0.7, 1.0), (0.0, 0.0), (0.7, 1.0), (0.7, -1.0)]), False),
    "X": (strokes([(-0.7, 1.0), (0.7, -1.0), (0.7, 1.0), (-0.7, -1.0)]), False),
    "e": (strokes([(-0.6, 0.0), (0.6, 0.0)], arc(0, 0, 0.6, 0.8, 0, 320, 28)), False),
}


def _heart(n: int = 48) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    x = 16 * np.sin(t) ** 3
    y = 13 * np.cos(t) - 5 * np.cos(2 * t) - 2 * np.cos(3 * t) - np.cos(4 * t)
    return np.stack([x / 17.0, (y + 2.5) / 15.0], axis=-1)


def _polygon(corners: int, step: int = 1, clockwise: bool = False) -> np.ndarray:
    k = np.arange(corners) * step * (-1 if clockwise else 1)
    a = np.radians(90.0 + 360.0 * k / corners)
    return np.stack([0.8 * np.cos(a), 0.9 * np.sin(a)], axis=-1)


def _spiral(turns: float = 2.0, n: int = 60) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * np.pi * turns, n)
    r = np.linspace(0.12, 0.95, n)
    return np.stack([0.8 * r * np.cos(a), r * np.sin(a)], axis=-1)


#: A second held-out set, drawn up on 2026-12-14 after the first had been looked at three times, and measured
#: once: shapes, letters and signs that are in neither the library, the development set nor the first set.
HELDOUT2_SHAPES: dict[str, Shape] = {
    "heart": (_heart(), True),
    "star": (_polygon(5, step=2), True),
    "pentagon_cw": (_polygon(5, clockwise=True), True),
    "hourglass": (np.array([(-0.6, 1.0), (0.6, 1.0), (-0.6, -1.0), (0.6, -1.0)]), True),
    "spiral": (_spiral(), False),
    "check": (strokes([(-0.6, 0.1), (-0.2, -0.6), (0.7, 0.9)]), False),
    "lightning": (strokes([(0.3, 1.0), (-0.4, 0.0), (0.4, 0.0), (-0.3, -1.0)]), False),
    "arrow": (strokes([(-0.8, 0.0), (0.8, 0.0), (0.4, 0.45), (0.8, 0.0), (0.4, -0.45)]), False),
    "K": (strokes([(-0.5, 1.0), (-0.5, -1.0), (0.5, 1.0), (-0.5, 0.0), (0.5, -1.0)]), False),
    "R": (strokes([(-0.5, -1.0), (-0.5, 1.0), (0.1, 1.0)], arc(0.1, 0.5, 0.45, 0.5, 90, -90, 14),
                  [(-0.5, 0.0), (0.5, -1.0)]), False),
    "E": (strokes([(0.6, 1.0), (-0.6, 1.0), (-0.6, 0.0), (0.4, 0.0), (-0.6, 0.0), (-0.6, -1.0), (0.6, -1.0)]), False),
    "q": (strokes(arc(0, 0.3, 0.5, 0.6, 0, 360, 28), [(0.5, -1.0), (0.8, -0.7)]), False),
}


def _sine(periods: float = 2.0, n: int = 48) -> np.ndarray:
    x = np.linspace(-0.9, 0.9, n)
    return np.stack([x, 0.5 * np.sin(np.pi * periods * (x + 0.9) / 1.8)], axis=-1)


def _loops(count: int = 3, n_per: int = 20) -> np.ndarray:
    """Cursive ``e e e``: a baseline running right with a counter-clockwise loop at each step."""
    parts = []
    for k in range(count):
        cx = -0.6 + 0.6 * k
        parts.append(arc(cx, 0.15, 0.3, 0.45, 200, 560, n_per))
    return strokes(*parts)


#: A third held-out set, drawn up on 2026-12-14 after the second had been measured and before anything was
#: changed for it: none of these is in the library, the development set or the first two held-out sets.
HELDOUT3_SHAPES: dict[str, Shape] = {
    "F": (strokes([(0.6, 1.0), (-0.5, 1.0), (-0.5, -1.0), (-0.5, 0.1), (0.3, 0.1)]), False),
    "H": (strokes([(-0.6, 1.0), (-0.6, -1.0), (-0.6, 0.0), (0.6, 0.0), (0.6, 1.0), (0.6, -1.0)]), False),
    "plus": (strokes([(0.0, 1.0), (0.0, -1.0), (-0.8, 0.0), (0.8, 0.0)]), False),
    "caret": (strokes([(-0.8, -0.6), (0.0, 0.8), (0.8, -0.6)]), False),
    "greater": (strokes([(-0.7, 0.9), (0.7, 0.0), (-0.7, -0.9)]), False),
    "less": (strokes([(0.7, 0.9), (-0.7, 0.0), (0.7, -0.9)]), False),
    "house": (np.array([(-0.7, -1.0), (-0.7, 0.2), (0.0, 1.0), (0.7, 0.2), (0.7, -1.0)]), True),
    "frown": (arc(0, -0.6, 0.9, 1.2, 180, 0, 24), False),
    "sine": (_sine(), False),
    "loops": (_loops(), False),
    "m": (strokes([(-0.8, 0.6), (-0.8, -0.8), (-0.8, 0.1)], arc(-0.4, 0.1, 0.4, 0.5, 180, 0, 12),
                  [(0.0, -0.8), (0.0, 0.1)], arc(0.4, 0.1, 0.4, 0.5, 180, 0, 12), [(0.8, -0.8)]), False),
    "r": (strokes([(-0.4, 0.6), (-0.4, -1.0), (-0.4, 0.1)], arc(0.1, 0.1, 0.5, 0.5, 180, 45, 10)), False),
}


#: A fourth held-out set, drawn up on 2026-12-14 after every change of that day, as the issue's own probe is
#: made (8 shapes, 10 repetitions): it holds a clockwise diamond (the development set has the counter-clockwise
#: one), so direction is tested on a shape that was tuned on only the other way round.
HELDOUT4_SHAPES: dict[str, Shape] = {
    "diamond_cw": (np.array([(0.0, 1.0), (0.7, 0.0), (0.0, -1.0), (-0.7, 0.0)]), True),
    "triangle_down": (np.array([(-0.8, 0.8), (0.8, 0.8), (0.0, -0.9)]), True),
    "bowtie": (np.array([(-0.8, 0.7), (0.8, -0.7), (0.8, 0.7), (-0.8, -0.7)]), True),
    "crescent": (np.concatenate([arc(0, 0, 0.8, 1.0, 90, 270, 20), arc(0.35, 0, 0.45, 1.0, 270, 90, 20)]), True),
    "pi": (strokes([(-0.8, 0.8), (0.8, 0.8), (-0.4, 0.8), (-0.4, -1.0), (0.4, -1.0), (0.4, 0.8)]), False),
    "omega": (strokes([(-0.9, -0.9), (-0.4, -0.9)], arc(0, 0.0, 0.6, 0.9, 225, -45, 24), [(0.4, -0.9), (0.9, -0.9)]),
              False),
    "hook": (strokes([(0.0, 1.0), (0.0, -0.5)], arc(-0.4, -0.5, 0.4, 0.5, 0, -180, 14)), False),
    "vertical_wave": (np.stack([0.5 * np.sin(np.linspace(0, 4 * np.pi, 48)), np.linspace(1, -1, 48)], axis=-1), False),
}
