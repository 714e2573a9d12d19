"""Sensing benchmark: per-frame time of the whole pipeline vs an OpenCV blob baseline, and both trackers' accuracy.

Run ``python bench/bench_sensing.py``: one core, prints a table, writes bench/results/sensing.json.
The speed table runs each size under each camera motion model: ``fixed`` (a webcam on a desk),
``head`` (the robot's head camera, its servo pose given: here still) and ``image`` (no pose: the
view followed from the image alone); ratios are to the baseline measured in the same run.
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
MODELS = ("fixed", "head", "image")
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


def head_pose(truth: dict) -> tuple[float, float]:
    """The camera's (azimuth, elevation) from the sim's head (pan + left is azimuth - right), as motion publishes it."""
    pan_tilt = truth.get("head") or (0.0, 0.0)
    return -pan_tilt[0], pan_tilt[1]


def run(frames, seed: int = 0, with_head: bool = False, **sensing) -> dict:
    """Time and score the pipeline and the baseline on the same frames (``sensing`` overrides config keys;
    ``with_head``: the head's pose is given with each frame)."""
    cfg = load_config(overrides=[f"ssga1.seed={seed}"] + [f"sensing.{k}={v}" for k, v in sensing.items()])
    pipe, base = SensingPipeline(cfg.sensing, cfg.ssga1, cfg.camera.hfov_deg), BlobCentroid(cfg.sensing)
    t_pipe, t_base, s_pipe, s_base = [], [], GloveScore(), GloveScore()
    stages: dict[str, list[float]] = {"human": [], "hand": []}
    person_ok: list[bool] = []
    for i, img, truth in frames:
        frame = CameraFrame(i, 0.0, img)
        t0 = time.perf_counter()
        r = pipe.process(frame, head_pose(truth) if with_head else None)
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
    cfg = load_config()
    sim = cfg.sim
    out: dict = {"frames": args.frames, "speed": {}, "accuracy": {}}
    lens = {"hfov_deg": cfg.camera.hfov_deg}  # the sim's camera, the one sensing assumes
    for w, h in SIZES:
        frames = list(render_sequence(sim, args.frames, camera_width=w, camera_height=h, **lens))
        out["speed"][f"{w}x{h}"] = {model: run(frames, with_head=model == "head", camera_motion=f'"{model}"')
                                    for model in MODELS}
        if (w, h) == (160, 120):
            out["accuracy"]["clean"] = run(frames)
    out["accuracy"]["distractor"] = run(list(render_sequence(sim, args.frames, distractor=True, **lens)))
    for name, options in HARD_SCENES.items():
        out["accuracy"][name] = run(list(render_sequence(sim, args.frames, **options, **lens)))
    panned = list(render_sequence(sim, args.frames, head=pan, **lens))
    out["moving_head"] = {"head": run(panned, with_head=True), "image": run(panned, camera_motion='"image"'),
                          "fixed": run(panned, camera_motion='"fixed"')}

    print(f"sensing pipeline vs OpenCV baseline (HSV inRange + largest blob), one core, {args.frames} frames per set")
    print(f"{'size':>9} {'motion':>6} | {'pipeline ms p50':>15} {'p95':>6} | {'baseline ms p50':>15} {'p95':>6} | "
          f"{'ratio p50':>9} | {'median px':>9} {'found|vis':>9}")
    for size, by_model in out["speed"].items():
        for model, r in by_model.items():
            r["ratio_p50"] = r["pipeline_ms"]["median"] / r["baseline_ms"]["median"]
            print(f"{size:>9} {model:>6} | {r['pipeline_ms']['median']:15.3f} {r['pipeline_ms']['p95']:6.3f} | "
                  f"{r['baseline_ms']['median']:15.3f} {r['baseline_ms']['p95']:6.3f} | {r['ratio_p50']:9.2f} | "
                  f"{r['pipeline']['median_px']:9.2f} {r['pipeline']['found_rate']:9.3f}")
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
    for model in MODELS:
        stage = out["speed"]["160x120"][model]["stage_ms"]
        print(f"160x120 {model} stage medians: human search {stage['human']:.3f} ms, glove {stage['hand']:.3f} ms")
    write_json(RESULTS, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
