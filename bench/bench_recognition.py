"""Recognition benchmark: FSNN + SOM learning online against the $P point-cloud recognizer (dollarpy).

Run ``python -m bench.bench_recognition`` (or ``--quick``). Sets: the sim's gesture library
and the held-out digits and letters (``evaluation/heldout_gestures.py``, never tuned on),
each shape repeated with a speed profile +-50 % within the gesture, size, place, start point
(closed shapes), jitter and pixel noise, shown once in shuffled order. The SOM learns while it
recognises (one ``Som.learn`` per gesture, as a trial does); the node it names then is scored.
"Before" is the encoding fed frame by frame (one view, the earlier novelty threshold 0.45),
with the paper's 10 nodes and with as many as now. Prints a table and
writes ``bench/results/recognition.json``.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from common.config.learning import FsnnConfig, SomConfig  # noqa: E402
from motion_cpu.learning.encoding import encode_gesture, encoding_length  # noqa: E402
from motion_cpu.learning.fsnn import Fsnn  # noqa: E402
from motion_cpu.learning.som import Som  # noqa: E402
from evaluation.heldout_gestures import HELDOUT2_SHAPES, HELDOUT3_SHAPES, HELDOUT4_SHAPES, HELDOUT_SHAPES  # noqa: E402
from evaluation.synthetic_gestures import (DEV_SHAPES, HandVariation, clustering_scores,  # noqa: E402
                                           library_shapes, shape_dataset)
from bench.report import write_json  # noqa: E402

RESULTS = ROOT / "bench" / "results" / "recognition.json"

#: The recognition settings before: frames fed as they came, one view, the earlier thresholds, 10 nodes.
BEFORE = (replace(FsnnConfig(), smooth_frames=1, resample_points=0, views_per_axis=1, trace_decay=0.8),
          replace(SomConfig(), nodes=10, novelty_threshold=0.45, answer_threshold=0.8))
#: The same encoding with as many nodes as now: what the encoding alone changes.
BEFORE_NODES = (BEFORE[0], replace(BEFORE[1], nodes=SomConfig().nodes))
AFTER = (FsnnConfig(), SomConfig())


def shape_sets() -> dict[str, dict]:
    """The sets by name: ``library`` (sim gestures), ``dev`` (the tuning set: library and letters), ``held-out``,
    ``held-out-2`` to ``held-out-4`` (fresh sets, each drawn up before it was first measured)."""
    return {"library": library_shapes(), "dev": {**library_shapes(), **DEV_SHAPES}, "held-out": HELDOUT_SHAPES,
            "held-out-2": HELDOUT2_SHAPES, "held-out-3": HELDOUT3_SHAPES,
            "held-out-4": HELDOUT4_SHAPES}


def online_run(paths: list[np.ndarray], labels: list[str], fsnn_cfg: FsnnConfig = FsnnConfig(),
               som_cfg: SomConfig = SomConfig(), seed: int = 0) -> dict:
    """Meet each gesture once, in order: encode (the FSNN learns), ``Som.learn``; score the nodes named."""
    fsnn = Fsnn(fsnn_cfg)
    som = Som(encoding_length(fsnn_cfg.grid), som_cfg, seed=seed)
    t0 = time.perf_counter()
    matches = [som.learn(encode_gesture(p, fsnn, learn=True)) for p in paths]
    ms = 1000.0 * (time.perf_counter() - t0) / len(paths)
    scores = clustering_scores([m.node for m in matches], labels)
    known_qe = [m.quantisation_error for m in matches if not m.is_new]
    scores.update(ms_per_gesture=ms, qe_known_p95=float(np.percentile(known_qe, 95)) if known_qe else None)
    return scores


def _points(path: np.ndarray):
    from dollarpy import Point

    return [Point(float(u), float(v), 1) for u, v in path]  # fresh objects: dollarpy modifies its input


def dollar_run(paths: list[np.ndarray], labels: list[str], templates: list[np.ndarray],
               template_labels: list[str]) -> dict:
    """$P accuracy (overall and per class) with the given labelled templates."""
    from dollarpy import Recognizer, Template

    recognizer = Recognizer([Template(name, _points(p)) for p, name in zip(templates, template_labels)])
    t0 = time.perf_counter()
    got = np.array([recognizer.recognize(_points(p))[0] for p in paths], dtype=object)
    ms = 1000.0 * (time.perf_counter() - t0) / len(paths)
    labels_a = np.array(labels)
    per_class = {name: float(np.mean(got[labels_a == name] == name)) for name in dict.fromkeys(labels)}
    return {"accuracy": float(np.mean(got == labels_a)), "per_class": per_class, "ms_per_gesture": ms}


def run_set(name: str, shapes: dict, seeds: list[int], repetitions: int, dollar_templates: int) -> dict:
    """Before and after FSNN + SOM, and $P, on ``len(seeds)`` seeded data sets of one shape set."""
    out: dict = {"classes": len(shapes), "repetitions": repetitions, "before": [], "before_nodes": [], "after": [],
                 "dollar_p": []}
    for seed in seeds:
        paths, labels = shape_dataset(shapes, repetitions, seed, HandVariation())
        out["before"].append(online_run(paths, labels, *BEFORE, seed=seed))
        out["before_nodes"].append(online_run(paths, labels, *BEFORE_NODES, seed=seed))
        out["after"].append(online_run(paths, labels, *AFTER, seed=seed))
        if dollar_templates:
            tpl, tpl_labels = shape_dataset(shapes, dollar_templates, seed + 50_000, HandVariation())
            out["dollar_p"].append(dollar_run(paths, labels, tpl, tpl_labels))
    return out


def _row(label: str, runs: list[dict], classes: int) -> str:
    purity = [r["purity"] for r in runs]
    own90 = [r["classes_own_90"] for r in runs]
    merged = sum(len(r["merged"]) for r in runs)
    return (f"{label:<24} {np.mean(purity):>7.3f} {min(purity):>6.3f} {np.mean(own90):>5.1f}/{classes:<3} "
            f"{np.mean([r['nodes_used'] for r in runs]):>6.1f} {merged:>7} {np.mean([r['ms_per_gesture'] for r in runs]):>6.1f}")


def main(argv: list[str] | None = None) -> dict:
    """Run every set; print the tables, write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 data sets per set instead of 5")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--templates", type=int, default=1, help="$P templates per class (separate repetitions)")
    ap.add_argument("--repetitions", type=int, default=15)
    ap.add_argument("--sets", default="library,dev,held-out")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    runs = 2 if args.quick else args.runs
    sets = shape_sets()
    out: dict = {"runs": runs, "variation": vars(HandVariation()), "sets": {}}
    for name in args.sets.split(","):
        shapes = sets[name]
        tpl = 0 if name == "dev" else args.templates  # the tuning set is not a comparison
        r = run_set(name, shapes, list(range(runs)), args.repetitions, tpl)
        out["sets"][name] = r
        print(f"\n{name}: {len(shapes)} classes x {args.repetitions} repetitions, online in shuffled order, "
              f"{runs} seeded data sets")
        print(f"{'recognizer':<24} {'purity':>7} {'worst':>6} {'own>=90%':>9} {'nodes':>6} {'merged':>7} {'ms':>6}")
        print(_row(f"before ({BEFORE[1].nodes} nodes)", r["before"], len(shapes)))
        print(_row(f"before ({BEFORE_NODES[1].nodes} nodes)", r["before_nodes"], len(shapes)))
        print(_row(f"FSNN+SOM ({AFTER[1].nodes} nodes)", r["after"], len(shapes)))
        own = {c: np.mean([x["own_node"][c] for x in r["after"]]) for c in shapes}
        if not r["dollar_p"]:
            print("  own node (after) per class: " + ", ".join(f"{c} {own[c]:.2f}" for c in shapes))
            continue
        acc = [d["accuracy"] for d in r["dollar_p"]]
        classes_90 = np.mean([sum(v >= 0.9 for v in d["per_class"].values()) for d in r["dollar_p"]])
        print(f"{f'$P ({tpl} tpl/class)':<24} {np.mean(acc):>7.3f} {min(acc):>6.3f} {classes_90:>5.1f}/{len(shapes):<3} "
              f"{'-':>6} {'-':>7} {np.mean([d['ms_per_gesture'] for d in r['dollar_p']]):>6.1f}")
        dp = {c: np.mean([d["per_class"][c] for d in r["dollar_p"]]) for c in shapes}
        print("  own node (after) / $P per class: " + ", ".join(f"{c} {own[c]:.2f}/{dp[c]:.2f}" for c in shapes))
    print("\npurity: share of gestures on a node their class owns (the class with most gestures there);")
    print("own>=90%: classes with >= 90 % of their repetitions on a node of their own ($P: named right);")
    print("merged: classes (summed over data sets) that own no node; $P is supervised, the SOM is not")
    write_json(args.out, out)
    return out


if __name__ == "__main__":
    main()
