"""Ablation of eq. (4): what the FSNN's Hebbian weights add to recognition.

Run ``python -m bench.bench_ablation_eq4`` (or ``--quick``). Prints one table and writes
``bench/results/ablation_eq4.json``. Sets: ``stroke-order`` (``STROKE_ORDER_SHAPES``: pairs
that draw the same strokes in another order, so only the order of spikes tells them apart,
which is what eq. 4's weights record), the sim's library and the held-out set 1. Each set is
shown online as the robot meets it (``bench_recognition.online_run``: the network learns its
weights gesture by gesture and the SOM learns as it recognises), 5 seeded data sets.

Rows, for each set:
- ``zero weights``: eq. 4 off (the weights stay 0, so eq. 1's synaptic sum is 0);
- ``g=G xi=X``: eq. 4 on with gamma_wgt G and xi_wgt X (0.9 / 0.5 before, 0.99 / 0.1 now).

Columns: online purity and merged classes (``clustering_scores``), the worst class pair's
margin (distance between the two class means over the sum of their RMS spreads, on encodings
of the whole data set taken after it was learned), the mean encoding change from zero weights
(how much the weights move an encoding at all; the novelty threshold is 0.35) and the mean
|w| after a data set. Also the Hebbian coincidences p_i(t) p_j(t-1) per gesture.
"""
from __future__ import annotations

import argparse
import platform
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench.report import write_json  # noqa: E402
from common.config.learning import FsnnConfig, SomConfig  # noqa: E402
from evaluation.heldout_gestures import HELDOUT_SHAPES  # noqa: E402
from evaluation.synthetic_gestures import (HandVariation, Shape, clustering_scores, library_shapes,  # noqa: E402
                                           shape_dataset, strokes)
from motion_cpu.learning.encoding import encode_gesture, encoding_length, prepare_path  # noqa: E402
from motion_cpu.learning.fsnn import Fsnn  # noqa: E402
from motion_cpu.learning.som import Som  # noqa: E402

RESULTS = ROOT / "bench" / "results" / "ablation_eq4.json"

#: Pairs drawing the same strokes in another order (the hand moves on between strokes).
STROKE_ORDER_SHAPES: dict[str, Shape] = {
    # An L: down the stem, then right along the foot; and from the foot's end back and up.
    "L down-right": (strokes([(-0.5, 1.0), (-0.5, -1.0), (0.6, -1.0)]), False),
    "L left-up": (strokes([(0.6, -1.0), (-0.5, -1.0), (-0.5, 1.0)]), False),
    # A plus: the vertical stroke first, or the horizontal one.
    "+ vertical first": (strokes([(0.0, 1.0), (0.0, -1.0), (-0.8, 0.0), (0.8, 0.0)]), False),
    "+ horizontal first": (strokes([(-0.8, 0.0), (0.8, 0.0), (0.0, 1.0), (0.0, -1.0)]), False),
    # A T: the bar then the stem, or the stem (bottom up) then the bar.
    "T bar first": (strokes([(-0.8, 1.0), (0.8, 1.0), (0.0, 1.0), (0.0, -1.0)]), False),
    "T stem first": (strokes([(0.0, -1.0), (0.0, 1.0), (-0.8, 1.0), (0.8, 1.0)]), False),
    # Two bars (=): the top one first, or the bottom one, both left to right.
    "= top first": (strokes([(-0.8, 0.5), (0.8, 0.5), (-0.8, -0.5), (0.8, -0.5)]), False),
    "= bottom first": (strokes([(-0.8, -0.5), (0.8, -0.5), (-0.8, 0.5), (0.8, 0.5)]), False),
}

#: gamma_wgt 0.9 forgets within ~10 of a gesture's 96 steps (0.9^96 ~ 4e-5); 0.99 keeps a third
#: of an early coincidence at the gesture's end (0.99^96 ~ 0.38): the time scale of a gesture.
SETTINGS = (("zero weights", None), ("g=0.9 xi=0.5 (before)", (0.9, 0.5)), ("g=0.99 xi=0.5", (0.99, 0.5)),
            ("g=0.99 xi=0.1 (default)", (0.99, 0.1)), ("g=0.999 xi=0.05", (0.999, 0.05)))


def shape_sets() -> dict[str, dict]:
    return {"stroke-order": STROKE_ORDER_SHAPES, "library": library_shapes(), "held-out": HELDOUT_SHAPES}


def _margin(x: np.ndarray, labels: list[str]) -> float:
    """Worst class pair: distance of the two means over the sum of their RMS spreads."""
    lab = np.array(labels)
    names = list(dict.fromkeys(labels))
    means = {c: x[lab == c].mean(axis=0) for c in names}
    spread = {c: float(np.sqrt(np.mean(np.sum((x[lab == c] - means[c]) ** 2, axis=1)))) for c in names}
    return min(float(np.linalg.norm(means[a] - means[b])) / (spread[a] + spread[b] + 1e-12)
               for i, a in enumerate(names) for b in names[i + 1:])


def run(paths: list[np.ndarray], labels: list[str], setting, seed: int) -> dict:
    """Online: encode (eq. 4 learning if on) and Som.learn each gesture in turn; then re-encode all with the final weights."""
    cfg = FsnnConfig() if setting is None else replace(FsnnConfig(), gamma_wgt=setting[0], xi_wgt=setting[1])
    fsnn = Fsnn(cfg)
    som = Som(encoding_length(cfg.grid), SomConfig(), seed=seed)
    nodes = [som.learn(encode_gesture(p, fsnn, learn=setting is not None)).node for p in paths]
    scores = clustering_scores(nodes, labels)
    x = np.array([encode_gesture(p, fsnn, learn=False) for p in paths])
    zero = Fsnn(cfg)
    x0 = np.array([encode_gesture(p, zero, learn=False) for p in paths])
    return {"purity": scores["purity"], "merged": scores["merged"], "margin": _margin(x, labels),
            "change": float(np.mean(np.linalg.norm(x - x0, axis=1))), "mean_abs_w": float(np.mean(np.abs(fsnn.weights)))}


def coincidences(paths: list[np.ndarray]) -> float:
    """Mean number of p_i(t) p_j(t-1) = 1 (i != j) per gesture, the events eq. 4 learns from."""
    cfg = FsnnConfig()
    fsnn = Fsnn(cfg)
    counts = []
    for p in paths:
        s = fsnn.run(prepare_path(p, cfg), learn=False).spikes
        c = s[:-1].T @ s[1:]
        counts.append(float(c.sum() - np.trace(c)))
    return float(np.mean(counts))


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 data sets per set instead of 5")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--repetitions", type=int, default=10)
    ap.add_argument("--sets", default="stroke-order,library,held-out")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    runs = 2 if args.quick else args.runs
    sets = shape_sets()
    out: dict = {"runs": runs, "repetitions": args.repetitions, "python": platform.python_version(), "sets": {}}
    lines = []
    for name in args.sets.split(","):
        shapes = sets[name]
        data = [shape_dataset(shapes, args.repetitions, seed, HandVariation()) for seed in range(runs)]
        res = {label: [run(p, lab, s, seed) for seed, (p, lab) in enumerate(data)] for label, s in SETTINGS}
        co = coincidences(data[0][0])
        out["sets"][name] = {"classes": len(shapes), "coincidences_per_gesture": co, "rows": res}
        for label, rs in res.items():
            lines.append(f"{name:<13} {len(shapes):>3} {label:<24} {np.mean([r['purity'] for r in rs]):>7.3f} "
                         f"{sum(len(r['merged']) for r in rs):>6} {np.mean([r['margin'] for r in rs]):>7.2f} "
                         f"{np.mean([r['change'] for r in rs]):>7.3f} {np.mean([r['mean_abs_w'] for r in rs]):>7.4f}")
        lines.append(f"{name:<13} Hebbian coincidences p_i(t) p_j(t-1) per gesture: {co:.1f}")
        print(f"  done {name}", file=sys.stderr, flush=True)
    print(f"Eq. 4 ablation: online, {args.repetitions} repetitions per class, {runs} seeded data sets per set")
    print(f"{'set':<13} {'cls':>3} {'weights':<24} {'purity':>7} {'merged':>6} {'margin':>7} {'change':>7} {'mean|w|':>7}")
    print("\n".join(lines))
    write_json(args.out, out)
    return out


if __name__ == "__main__":
    main()
