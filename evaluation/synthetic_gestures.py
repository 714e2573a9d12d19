"""Synthetic hand paths in image pixels, for tests and benchmarks: the sim's gesture library and stroke shapes.

The camera faces the person: the person's +x (their right) appears at the image's left and
+y (up) at the top, so u = cx - scale * x and v = cy - scale * y, plus pixel noise. A shape
is a polyline in the person's plane; a repetition varies its speed profile along the path
(the hand speeding up and slowing down), size, place, start point (closed shapes) and noise.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A shape: its polyline (n, 2) in the person's plane (x right, y up, about [-1, 1]) and whether it is closed.
Shape = tuple[np.ndarray, bool]


def plane_to_image(path_xy: np.ndarray, *, center_px: tuple[float, float] = (80.0, 60.0),
                   scale_px: float = 35.0) -> np.ndarray:
    """The person's hand plane (n, 2) in [-1, 1] as the robot's camera sees it, (n, 2) pixels."""
    path_xy = np.asarray(path_xy, dtype=float)
    return np.stack([center_px[0] - scale_px * path_xy[:, 0], center_px[1] - scale_px * path_xy[:, 1]], axis=-1)


def gesture_dataset(repetitions: int = 10, seed: int = 0, *, noise_px: float = 1.0, offset_px: float = 10.0,
                    start_phase: bool = False, names: tuple[str, ...] | None = None
                    ) -> tuple[list[np.ndarray], list[str]]:
    """``repetitions`` varied paths (n, 2) in pixels per library gesture (speed, size +-20 %), and their labels."""
    from sim.gesture_library import GESTURE_NAMES, Variation, varied

    rng = np.random.default_rng(seed)
    variation = Variation(speed=0.2, size=0.2, offset=0.0, start_phase=start_phase)
    paths, labels = [], []
    for name in names or GESTURE_NAMES:
        for _ in range(repetitions):
            uv = plane_to_image(varied(name, rng, variation))
            uv = uv + rng.uniform(-offset_px, offset_px, size=2) + rng.normal(0.0, noise_px, size=uv.shape)
            paths.append(uv)
            labels.append(name)
    return paths, labels


# --- stroke shapes --------------------------------------------------------------------------------

def arc(cx: float, cy: float, rx: float, ry: float, a0_deg: float, a1_deg: float, n: int = 24) -> np.ndarray:
    """Points of an elliptic arc from angle a0 to a1 (degrees, counter-clockwise positive, 0 = +x)."""
    a = np.radians(np.linspace(a0_deg, a1_deg, n))
    return np.stack([cx + rx * np.cos(a), cy + ry * np.sin(a)], axis=-1)


def strokes(*parts) -> np.ndarray:
    """One continuous hand path from strokes (arrays or point lists): the hand moves on between them."""
    return np.concatenate([np.asarray(p, dtype=float).reshape(-1, 2) for p in parts])


def library_shapes(samples: int = 240) -> dict[str, Shape]:
    """The sim library's gestures as dense closed polylines (they are periodic in their phase)."""
    from sim.gesture_library import SHAPES

    s = np.arange(samples) / samples
    return {name: (fn(s), True) for name, fn in SHAPES.items()}


#: Letters for tuning (a development set); none of them is in the held-out set.
DEV_SHAPES: dict[str, Shape] = {
    "C": (arc(0, 0, 0.7, 1.0, 60, 300), False),
    "L": (strokes([(-0.5, 1.0), (-0.5, -1.0), (0.6, -1.0)]), False),
    "N": (strokes([(-0.6, -1.0), (-0.6, 1.0), (0.6, -1.0), (0.6, 1.0)]), False),
    "S": (strokes(arc(0, 0.5, 0.6, 0.5, 30, 270), arc(0, -0.5, 0.6, 0.5, 90, -150)), False),
    "U": (strokes([(-0.6, 1.0)], arc(0, -0.4, 0.6, 0.6, 180, 360), [(0.6, 1.0)]), False),
    "V": (strokes([(-0.7, 1.0), (0.0, -1.0), (0.7, 1.0)]), False),
    "W": (strokes([(-0.9, 1.0), (-0.45, -1.0), (0.0, 0.4), (0.45, -1.0), (0.9, 1.0)]), False),
    "Z": (strokes([(-0.6, 1.0), (0.6, 1.0), (-0.6, -1.0), (0.6, -1.0)]), False),
    "D": (strokes([(-0.5, -1.0), (-0.5, 1.0)], arc(-0.5, 0.0, 1.1, 1.0, 90, -90)), True),
    "diamond_ccw": (strokes([(0.0, 1.0), (-0.7, 0.0), (0.0, -1.0), (0.7, 0.0)]), True),
    # Pairs that differ in a detail (n / h, P / D / b, C / G, U / J, T / Y), so tuning sees near misses.
    "n": (strokes([(-0.5, 0.2), (-0.5, -1.0), (-0.5, -0.2)], arc(0, -0.2, 0.5, 0.4, 180, 0, 16), [(0.5, -1.0)]), False),
    "h": (strokes([(-0.5, 1.0), (-0.5, -1.0), (-0.5, -0.2)], arc(0, -0.2, 0.5, 0.4, 180, 0, 16), [(0.5, -1.0)]), False),
    "P": (strokes([(-0.5, -1.0), (-0.5, 1.0)], arc(-0.5, 0.5, 0.9, 0.5, 90, -90, 16)), False),
    "b": (strokes([(-0.5, 1.0), (-0.5, -1.0)], arc(-0.5, -0.5, 0.9, 0.5, -90, 90, 16)), False),
    "G": (strokes(arc(0, 0, 0.7, 1.0, 60, 360, 28), [(0.0, 0.0)]), False),
    "J": (strokes([(0.4, 1.0)], arc(-0.1, -0.5, 0.5, 0.5, 0, -180, 16)), False),
    "T": (strokes([(-0.7, 1.0), (0.7, 1.0), (0.0, 1.0), (0.0, -1.0)]), False),
    "Y": (strokes([(-0.7, 1.0), (0.0, 0.0), (0.7, 1.0), (0.0, 0.0), (0.0, -1.0)]), False),
}


@dataclass(frozen=True)
class HandVariation:
    """How repetitions of a shape differ, as a person's do."""

    #: Speed along the path varies smoothly within a gesture by up to this fraction (0.5: 0.5x-1.5x).
    speed_profile: float = 0.5
    #: Duration of a repetition (s), drawn uniformly.
    duration_s: tuple[float, float] = (1.5, 3.0)
    rate_hz: float = 30.0
    #: The shape's larger half-extent in the image (px), drawn uniformly.
    size_px: tuple[float, float] = (20.0, 40.0)
    #: The shape's centre moves by up to this much from the image centre, each axis (px).
    offset_px: float = 20.0
    #: Random start point along closed shapes.
    start_point: bool = True
    #: Pixel noise of the tracker (std, px) and jitter of the shape's vertices (fraction of its size).
    noise_px: float = 1.0
    jitter: float = 0.03


def speed_profile(rng: np.random.Generator, amplitude: float, samples: int = 200) -> np.ndarray:
    """Relative speed (samples,) along the path in [1 - amplitude, 1 + amplitude]: smooth, random, reaching both ends."""
    s = np.linspace(0.0, 1.0, samples)
    g = sum(rng.normal() * np.sin(2 * np.pi * k * s + rng.uniform(0, 2 * np.pi)) for k in (1, 2, 3))
    g = (g - g.min()) / max(1e-9, g.max() - g.min())  # 0..1
    return 1.0 + amplitude * (2.0 * g - 1.0)


def _closed_start(poly: np.ndarray, fraction: float) -> np.ndarray:
    """The closed polyline (returning to its first point) started a ``fraction`` of its length later."""
    ring = np.vstack([poly, poly[:1]])
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ring, axis=0), axis=1))])
    at = fraction * cum[-1]
    k = int(np.searchsorted(cum, at, side="right")) - 1
    k = min(k, len(ring) - 2)
    w = (at - cum[k]) / max(1e-12, cum[k + 1] - cum[k])
    p = ring[k] + w * (ring[k + 1] - ring[k])
    return np.vstack([p, ring[k + 1:-1], ring[:k + 1], p])


def vary(shape: Shape, rng: np.random.Generator, variation: HandVariation = HandVariation()) -> np.ndarray:
    """One repetition of a shape as the camera sees it: (frames, 2) pixels at ``rate_hz``."""
    poly, closed = shape
    poly = np.asarray(poly, dtype=float)
    poly = poly + variation.jitter * rng.normal(size=poly.shape)
    if closed:
        poly = _closed_start(poly, rng.uniform(0.0, 1.0) if variation.start_point else 0.0)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    s = cum / cum[-1]
    speed = speed_profile(rng, variation.speed_profile)
    grid = np.linspace(0.0, 1.0, len(speed))
    # Time to each point of the path: integral of ds / v(s), normalised to the drawn duration.
    t_grid = np.concatenate([[0.0], np.cumsum(np.diff(grid) * 2.0 / (speed[1:] + speed[:-1]))])
    duration = rng.uniform(*variation.duration_s)
    frames = max(4, int(round(duration * variation.rate_hz)))
    s_of_t = np.interp(np.linspace(0.0, t_grid[-1], frames), t_grid, grid)
    xy = np.stack([np.interp(s_of_t, s, poly[:, 0]), np.interp(s_of_t, s, poly[:, 1])], axis=-1)
    half = max(1e-9, np.max(np.abs(xy - (xy.max(axis=0) + xy.min(axis=0)) / 2)))
    size = rng.uniform(*variation.size_px)
    centre = (80.0 + rng.uniform(-variation.offset_px, variation.offset_px),
              60.0 + rng.uniform(-variation.offset_px, variation.offset_px))
    mid = (xy.max(axis=0) + xy.min(axis=0)) / 2
    uv = plane_to_image((xy - mid) / half, center_px=centre, scale_px=size)
    return uv + rng.normal(0.0, variation.noise_px, size=uv.shape)


def shape_dataset(shapes: dict[str, Shape], repetitions: int, seed: int,
                  variation: HandVariation = HandVariation()) -> tuple[list[np.ndarray], list[str]]:
    """``repetitions`` varied paths per shape, in shuffled order (as the robot meets them), and their labels."""
    rng = np.random.default_rng(seed)
    items = [(name, vary(shape, rng, variation)) for name, shape in shapes.items() for _ in range(repetitions)]
    order = rng.permutation(len(items))
    return [items[i][1] for i in order], [items[i][0] for i in order]


# --- scores ---------------------------------------------------------------------------------------

def node_agreement(nodes: list[int], labels: list[str]) -> tuple[float, bool]:
    """(share of gestures on their class's most common node, whether those nodes are all distinct).

    A class split over two nodes lowers the share; two classes sharing a node make the
    nodes not distinct (plain purity would hide such a merge).
    """
    nodes_a, labels_a = np.asarray(nodes), np.asarray(labels)
    majority, hits = {}, 0
    for name in dict.fromkeys(labels):
        mine = nodes_a[labels_a == name]
        values, counts = np.unique(mine, return_counts=True)
        majority[name] = int(values[np.argmax(counts)])
        hits += int(counts.max())
    return hits / len(nodes_a), len(set(majority.values())) == len(majority)


def clustering_scores(nodes: list, labels: list[str]) -> dict:
    """Purity, each class's own-node fraction, merges and splits of an assignment of gestures to nodes.

    A node belongs to the class with most gestures on it. A class's own-node fraction is the
    share of its gestures on the node it owns (0 if it owns none, i.e. it was merged into
    another class's node). Purity: share of gestures on a node their class owns.
    """
    nodes_a, labels_a = np.asarray(nodes, dtype=object), np.asarray(labels)
    classes = list(dict.fromkeys(labels))
    owner, on_owner = {}, 0
    for node in dict.fromkeys(nodes_a.tolist()):
        names, counts = np.unique(labels_a[nodes_a == node], return_counts=True)
        owner[node] = str(names[np.argmax(counts)])
        on_owner += int(counts.max())
    own = {}
    for name in classes:
        mine = nodes_a[labels_a == name]
        counts = [int(np.sum(mine == node)) for node, o in owner.items() if o == name]
        own[name] = max(counts, default=0) / len(mine)
    merged = [name for name in classes if not any(o == name for o in owner.values())]
    split = [name for name in classes if len({*nodes_a[labels_a == name].tolist()}) > 1]
    return {"purity": on_owner / len(nodes_a), "own_node": own, "min_own_node": min(own.values()),
            "classes_own_90": sum(v >= 0.9 for v in own.values()), "classes": len(classes),
            "merged": merged, "split": split, "nodes_used": len(owner)}
