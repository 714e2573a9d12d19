"""The sensing pipeline's CPU time per frame on a recorded story: its camera frames and head poses replayed.

Replays the frames of a recording (``hubot demo`` keeps one as ``session.mcap``; ``hubot record``)
into a fresh pipeline on one core, each with the head pose recorded before it (as
``hubot/report/stages.py`` does for Figs. 3-4), and prints the CPU time a frame (mean, p50, p95), on
frames where the view turned and where it stood still.

Run ``python bench/bench_story_sensing.py SESSION.mcap [--set sensing.KEY=VALUE ...]``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from bench.report import write_json  # noqa: E402
from common.config import load_config  # noqa: E402
from common.messages import CameraFrame  # noqa: E402
from hubot.report import session, stages  # noqa: E402
from sensing_cpu.pipeline import SensingPipeline  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", nargs="?", help="an MCAP recording of a session (skipped without one)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a config override")
    parser.add_argument("--quick", action="store_true", help="accepted for run-bench")
    args = parser.parse_args(argv)
    if args.recording is None:
        print("no recording given: run `hubot demo --quick` and pass its session.mcap")
        return 0
    cv2.setNumThreads(1)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    cfg = load_config(overrides=args.set)
    frames = list(stages.session_frames(session.load(args.recording), cfg.sensing.motion_model() == "head",
                                         cfg.motion.head_pose_rate_hz))
    pipe = SensingPipeline(cfg.sensing, cfg.ssga1, cfg.camera.hfov_deg)
    turning, still = [], []
    for number, image, head in frames:
        t0 = time.thread_time()
        pipe.process(CameraFrame(number, 0.0, image), head)
        (turning if pipe.human.view_turn != (0.0, 0.0) else still).append((time.thread_time() - t0) * 1e3)
    every = np.array(turning + still)
    out = {"frames": len(every), "mean_ms": float(every.mean()), "p50_ms": float(np.median(every)),
           "p95_ms": float(np.percentile(every, 95)), "turning_frames": len(turning),
           "turning_mean_ms": float(np.mean(turning)) if turning else 0.0, "still_mean_ms": float(np.mean(still)),
           "camera_motion": pipe.human.motion, "relearns": pipe.human.relearns}
    print(f"{out['frames']} frames ({out['camera_motion']}): CPU a frame mean {out['mean_ms']:.2f} ms, p50 "
          f"{out['p50_ms']:.2f}, p95 {out['p95_ms']:.2f}; view turning on {len(turning)} ({out['turning_mean_ms']:.2f} ms),"
          f" still on {len(still)} ({out['still_mean_ms']:.2f} ms); {out['relearns']} relearns")
    write_json(REPO / "bench" / "results" / "story_sensing.json", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
