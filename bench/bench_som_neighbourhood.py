"""Does a neighbourhood on the SOM's node line do anything? Ordering and purity, online.

Run ``python -m bench.bench_som_neighbourhood``. The development set (library + letters,
8 repetitions, 3 seeded data sets) is encoded once, then learned online as a trial does
(``Som.learn``), with the winner's update also applied to the used nodes around it, weighted
by exp(-d^2 / (2 r^2)) for a node d places away (the update the SOM had before 2026-12-18,
``radius_end`` r; r = 0 is the SOM as it is). Ordering: the rank correlation between the
distance of two classes' mean encodings and the distance of their nodes on the line, and the
line distance from each class's node to its nearest class's node against any other class's.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench.report import write_json  # noqa: E402
from common.config.learning import FsnnConfig, SomConfig  # noqa: E402
from evaluation.synthetic_gestures import (DEV_SHAPES, HandVariation, clustering_scores,  # noqa: E402
                                           library_shapes, shape_dataset)
from motion_cpu.learning.encoding import encode_gesture  # noqa: E402
from motion_cpu.learning.fsnn import Fsnn  # noqa: E402
from motion_cpu.learning.som import Som  # noqa: E402


class NeighbourhoodSom(Som):
    """The SOM with the old online neighbourhood: used map neighbours follow the winner."""

    def __init__(self, dim: int, config: SomConfig, seed: int, radius: float):
        super().__init__(dim, config, seed)
        self.radius = radius

    def learn(self, x):
        m = self.match(x)
        if m.is_new or self.radius <= 0:
            return super().learn(x)
        rate = max(self.config.online_rate, 1.0 / (self.hits[m.node] + 1))
        d = np.arange(len(self.weights)) - m.node
        h = np.exp(-d ** 2 / (2.0 * self.radius ** 2)) * self.used()
        self.weights += rate * h[:, None] * (x - self.weights)
        self.hits[m.node] += 1
        return m


def _rank_correlation(a, b) -> float:
    ra, rb = np.argsort(np.argsort(a)), np.argsort(np.argsort(b))
    return float(np.corrcoef(ra, rb)[0, 1])


RESULTS = ROOT / "bench" / "results" / "som_neighbourhood.json"


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 data set instead of 3")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    shapes = {**library_shapes(), **DEV_SHAPES}
    data = []
    rows = []
    for seed in range(1 if args.quick else 3):
        paths, labels = shape_dataset(shapes, 8, seed, HandVariation())
        fsnn = Fsnn(FsnnConfig())
        data.append((np.array([encode_gesture(p, fsnn, learn=False) for p in paths]), labels))
    print(f"SOM neighbourhood, online: development set ({len(shapes)} classes x 8), {len(data)} seeded data sets")
    print(f"{'radius':>6} {'purity':>7} {'rank corr':>9} {'to nearest class':>16} {'to any class':>12}")
    for radius in (0.0, 0.3, 1.0, 2.0, 3.0):
        purity, corr, nearest, anyp = [], [], [], []
        for seed, (x, labels) in enumerate(data):
            som = NeighbourhoodSom(x.shape[1], replace(SomConfig()), seed, radius)
            nodes = np.array([som.learn(v).node for v in x])
            purity.append(clustering_scores(nodes.tolist(), labels)["purity"])
            lab = np.array(labels)
            names = list(dict.fromkeys(labels))
            own = {c: np.bincount(nodes[lab == c]).argmax() for c in names}
            mean = {c: x[lab == c].mean(axis=0) for c in names}
            pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]]
            enc = [np.linalg.norm(mean[a] - mean[b]) for a, b in pairs]
            line = [abs(int(own[a]) - int(own[b])) for a, b in pairs]
            corr.append(_rank_correlation(enc, line))
            anyp += line
            for a in names:
                b = min((c for c in names if c != a), key=lambda c: np.linalg.norm(mean[a] - mean[c]))
                nearest.append(abs(int(own[a]) - int(own[b])))
        print(f"{radius:>6.1f} {np.mean(purity):>7.3f} {np.mean(corr):>+9.3f} {np.mean(nearest):>16.1f} "
              f"{np.mean(anyp):>12.1f}")
        rows.append({"radius": radius, "purity": float(np.mean(purity)), "rank_correlation": float(np.mean(corr)),
                     "line_distance_to_nearest_class": float(np.mean(nearest)),
                     "line_distance_to_any_class": float(np.mean(anyp))})
    out = {"classes": len(shapes), "repetitions": 8, "data_sets": len(data), "rows": rows}
    write_json(args.out, out)
    return out


if __name__ == "__main__":
    main()
