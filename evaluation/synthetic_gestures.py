"""Synthetic hand paths in image pixels from the sim's gesture library, for tests and benchmarks.

The camera faces the person: the person's +x (their right) appears at the image's left and
+y (up) at the top, so u = cx - scale * x and v = cy - scale * y, plus pixel noise.
"""
from __future__ import annotations

import numpy as np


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
