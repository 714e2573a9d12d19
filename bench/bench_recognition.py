"""Recognition benchmark: the FSNN + SOM pipeline against a $P point-cloud recognizer (dollarpy).

Run ``python -m bench.bench_recognition`` (or ``--quick``). Data: the sim's gesture library,
10 repetitions per gesture with seeded variation (speed and size +-20 %, position offsets,
pixel noise; start phase random with ``--start-phase``). Prints a table and writes
``bench/results/recognition.json``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from common.config.learning import FsnnConfig, SomConfig  # noqa: E402
from motion_cpu.learning.encoding import encode_gesture  # noqa: E402
from motion_cpu.learning.fsnn import Fsnn  # noqa: E402
from motion_cpu.learning.som import Som  # noqa: E402
from evaluation.synthetic_gestures import gesture_dataset, node_agreement  # noqa: E402
from bench.report import write_json  # noqa: E402

RESULTS = ROOT / "bench" / "results" / "recognition.json"


def som_run(seed: int, start_phase: bool, repetitions: int = 10, epochs: int | None = None) -> dict:
    """Learn one data set online (then refine), classify it and a fresh held-out set."""
    paths, labels = gesture_dataset(repetitions, seed=seed, start_phase=start_phase)
    held_paths, held_labels = gesture_dataset(repetitions, seed=seed + 10_000, start_phase=start_phase)
    fsnn = Fsnn(FsnnConfig())
    t0 = time.perf_counter()
    x = np.array([encode_gesture(p, fsnn) for p in paths])
    encode_ms = 1000.0 * (time.perf_counter() - t0) / len(paths)
    som = Som(x.shape[1], SomConfig(), seed=seed)
    som.fit(x, np.random.default_rng(seed), epochs=epochs)
    share, distinct = node_agreement([som.match(v).node for v in x], labels)
    held = np.array([encode_gesture(p, fsnn, learn=False) for p in held_paths])
    held_share, held_distinct = node_agreement([som.match(v).node for v in held], held_labels)
    return {"share": share, "distinct": distinct, "held_out_share": held_share, "held_out_distinct": held_distinct,
            "nodes_used": int(som.used().sum()), "encode_ms": encode_ms}


def _points(path: np.ndarray):
    from dollarpy import Point

    return [Point(float(u), float(v), 1) for u, v in path]  # fresh objects: dollarpy modifies its input


def dollar_run(seed: int, start_phase: bool, repetitions: int = 10) -> dict:
    """$P with one template per gesture (a separate seeded repetition); accuracy on the data set."""
    from dollarpy import Recognizer, Template

    paths, labels = gesture_dataset(repetitions, seed=seed, start_phase=start_phase)
    tpl_paths, tpl_labels = gesture_dataset(1, seed=seed + 20_000, start_phase=start_phase)
    recognizer = Recognizer([Template(name, _points(p)) for p, name in zip(tpl_paths, tpl_labels)])
    t0 = time.perf_counter()
    got = [recognizer.recognize(_points(p))[0] for p in paths]
    ms = 1000.0 * (time.perf_counter() - t0) / len(paths)
    labels_a, got_a = np.array(labels), np.array(got, dtype=object)
    per_class = {name: float(np.mean(got_a[labels_a == name] == name)) for name in dict.fromkeys(labels)}
    return {"accuracy": float(np.mean(got_a == labels_a)), "per_class": per_class, "ms_per_gesture": ms}


def main(argv: list[str] | None = None) -> dict:
    """Run both recognizers over several seeded data sets; print the table, write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 data sets instead of 10")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    runs = 3 if args.quick else args.runs
    out: dict = {"runs": runs, "repetitions": 10, "modes": {}}
    print(f"Recognition: 7 gestures x 10 repetitions, {runs} seeded data sets per row")
    print(f"{'recognizer':<22} {'start phase':<11} {'agreement':>9} {'min':>6} {'distinct':>8} "
          f"{'held-out':>8} {'ms/gesture':>10}")
    for start_phase in (False, True):
        soms = [som_run(seed, start_phase) for seed in range(runs)]
        dollars = [dollar_run(seed, start_phase) for seed in range(runs)]
        mode = "random" if start_phase else "fixed"
        out["modes"][mode] = {"som": soms, "dollar_p": dollars}
        share = [r["share"] for r in soms]
        print(f"{'FSNN+SOM (10 nodes)':<22} {mode:<11} {np.mean(share):>9.3f} {min(share):>6.3f} "
              f"{sum(r['distinct'] for r in soms):>4}/{runs:<3} {np.mean([r['held_out_share'] for r in soms]):>8.3f} "
              f"{np.mean([r['encode_ms'] for r in soms]):>10.1f}")
        acc = [r["accuracy"] for r in dollars]
        print(f"{'$P (dollarpy, 1 tpl)':<22} {mode:<11} {np.mean(acc):>9.3f} {min(acc):>6.3f} {'-':>8} "
              f"{'-':>8} {np.mean([r['ms_per_gesture'] for r in dollars]):>10.1f}")
        print("    $P per class (data set 0): " + ", ".join(f"{k} {v:.1f}" for k, v in dollars[0]["per_class"].items()))
    print("agreement: share of gestures on their class's most common node (SOM) or correctly named ($P);")
    print("distinct: data sets where the 7 classes took 7 different nodes; held-out: a fresh data set, SOM frozen")
    write_json(args.out, out)
    return out


if __name__ == "__main__":
    main()
