"""Sensing benchmark: per-frame time of the whole pipeline vs an OpenCV blob baseline, and both trackers' accuracy.

Run ``python bench/bench_sensing.py``: one core, prints a table, writes bench/results/sensing.json.
"""
from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from common.config import load_config  # noqa: E402
from common.messages import CameraFrame  # noqa: E402
from evaluation.baseline_tracker import BlobCentroid  # noqa: E402
from evaluation.tracking import GloveScore, iou  # noqa: E402
from sensing_cpu.pipeline import SensingPipeline  # noqa: E402
from sim.frames import render_sequence  # noqa: E402
from bench.report import write_json  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "sensing.json"
SIZES = [(160, 120), (320, 240), (640, 480)]
#: Scenes that fight back (sim/frames.py): a second blue object in motion, a bar in front of the glove, a fast blurred hand.
HARD_SCENES = {
    "blue_object": {"blue_object": True},
    "passer": {"passer": True},
    "fast_blur": {"blur_subframes": 5, "gesture_duration_s": 1.2},
}


def one_core() -> None:
    cv2.setNumThreads(1)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})


def pan(t_s: float) -> tuple[float, float]:
    """The moving-head scene: still, a 12 s sweep of +-0.25 rad pan and +-0.05 rad tilt from 4 s, still again."""
    if 4.0 <= t_s < 16.0:
        s = t_s - 4.0
        return 0.25 * np.sin(2 * np.pi * s / 12.0), 0.05 * np.sin(2 * np.pi * s / 6.0)
    return 0.0, 0.0


def run(frames, seed: int = 0, **sensing) -> dict:
    """Time and score the pipeline and the baseline on the same frames (``sensing`` overrides config keys)."""
    cfg = load_config(overrides=[f"ssga1.seed={seed}"] + [f"sensing.{k}={v}" for k, v in sensing.items()])
    pipe, base = SensingPipeline(cfg.sensing, cfg.ssga1), BlobCentroid(cfg.sensing)
    t_pipe, t_base, s_pipe, s_base = [], [], GloveScore(), GloveScore()
    stages: dict[str, list[float]] = {"human": [], "hand": []}
    person_ok: list[bool] = []
    for i, img, truth in frames:
        frame = CameraFrame(i, 0.0, img)
        t0 = time.perf_counter()
        r = pipe.process(frame)
        t1 = time.perf_counter()
        found, u, v = base.track(img)
        t2 = time.perf_counter()
        t_pipe.append((t1 - t0) * 1e3)
        t_base.append((t2 - t1) * 1e3)
        s_pipe.add(r.hand.found, r.hand.u, r.hand.v, truth["glove"], truth.get("blue_object"))
        s_base.add(found, u, v, truth["glove"], truth.get("blue_object"))
        for k in stages:
            stages[k].append(r.stage_ms[k])
        if truth["person_bbox"] is not None and i >= 90:  # after the walk-in
            person_ok.append(iou(r.human.bbox, truth["person_bbox"]) >= 0.5)
    return {"pipeline_ms": {"median": float(np.median(t_pipe)), "p95": float(np.percentile(t_pipe, 95))},
            "stage_ms": {k: float(np.median(v)) for k, v in stages.items()},
            "person_iou50": float(np.mean(person_ok)) if person_ok else float("nan"),
            "relearns": pipe.human.relearns,
            "baseline_ms": {"median": float(np.median(t_base)), "p95": float(np.percentile(t_base, 95))},
            "pipeline": s_pipe.summary(), "baseline": s_base.summary()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=900, help="frames per set (30 Hz; 900 = 30 s)")
    parser.add_argument("--quick", action="store_true", help="300 frames per set")
    args = parser.parse_args(argv)
    if args.quick:
        args.frames = 300
    one_core()
    sim = load_config().sim
    out: dict = {"frames": args.frames, "speed": {}, "accuracy": {}}
    for w, h in SIZES:
        frames = list(render_sequence(sim, args.frames, camera_width=w, camera_height=h))
        out["speed"][f"{w}x{h}"] = run(frames)
        if (w, h) == (160, 120):
            out["accuracy"]["clean"] = out["speed"][f"{w}x{h}"]
    out["accuracy"]["distractor"] = run(list(render_sequence(sim, args.frames, distractor=True)))
    for name, options in HARD_SCENES.items():
        out["accuracy"][name] = run(list(render_sequence(sim, args.frames, **options)))
    panned = list(render_sequence(sim, args.frames, head=pan))
    out["moving_head"] = {"follow_view": run(panned), "relearn": run(panned, follow_view="false")}

    print(f"sensing pipeline vs OpenCV baseline (HSV inRange + largest blob), one core, {args.frames} frames per set")
    print(f"{'size':>9} | {'pipeline ms p50':>15} {'p95':>6} | {'baseline ms p50':>15} {'p95':>6}")
    for size, r in out["speed"].items():
        print(f"{size:>9} | {r['pipeline_ms']['median']:15.3f} {r['pipeline_ms']['p95']:6.3f} | "
              f"{r['baseline_ms']['median']:15.3f} {r['baseline_ms']['p95']:6.3f}")
    print()
    print(f"{'set (160x120)':>14} {'tracker':>9} | {'median px':>9} {'p95 px':>8} {'found|vis':>9} {'silent|hid':>10}"
          f" {'false|abs':>9}")
    for name, r in out["accuracy"].items():
        for tracker in ("pipeline", "baseline"):
            s = r[tracker]
            print(f"{name:>14} {tracker:>9} | {s['median_px']:9.2f} {s['p95_px']:8.2f} "
                  f"{s['found_rate']:9.3f} {s['silent_rate']:10.3f} {s['false_rate']:9.3f}")
    print()
    print(f"{'moving head':>14} | {'person IoU>=0.5':>15} {'relearns':>8} {'glove median px':>15} {'found|vis':>9}")
    for name, r in out["moving_head"].items():
        s = r["pipeline"]
        print(f"{name:>14} | {r['person_iou50']:15.3f} {r['relearns']:8d} {s['median_px']:15.2f} {s['found_rate']:9.3f}")
    clean = out["speed"]["160x120"]["stage_ms"]
    print(f"\n160x120 stage medians: human search {clean['human']:.3f} ms, glove {clean['hand']:.3f} ms")
    write_json(RESULTS, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
