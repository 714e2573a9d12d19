"""Colour reduction ablation (paper Fig. 3 B): human search and the glove with the reduction off and at a few levels.

Run ``python bench/bench_ablation_colour.py [--quick] [--frames N]``: one core, prints a table, writes
bench/results/ablation_colour.json. Per scene and variant: phantom person detections (a person
reported where the truth has none, or with box IoU < 0.5), the person's box IoU >= 0.5 rate after the
walk-in, stray foreground (the share of the image changed outside the person's true box), memory
restarts, frames lost after a sudden lighting drop, the glove's found rate and median error, and the
human search stage's mean time per frame.
"""
from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench.bench_sensing import one_core, pan  # noqa: E402
from bench.report import write_json  # noqa: E402
from common.config import load_config  # noqa: E402
from common.messages import CameraFrame  # noqa: E402
from evaluation.tracking import GloveScore, iou  # noqa: E402
from motion_cpu.behaviour.search import sweep_points  # noqa: E402
from sensing_cpu.colour_reduction import ColourReduction  # noqa: E402
from sensing_cpu.pipeline import SensingPipeline  # noqa: E402
from sim.frames import render_sequence  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "ablation_colour.json"
#: The light drops by 40 % at once at this frame (after the walk-in) ...
DROP_FRAME = 150
#: ... and a frame counts as lost after it while the person (in the truth) is not found with IoU >= 0.5,
#: within this many frames.
DROP_WINDOW = 90
#: The person has walked in after this many frames (as in bench_sensing.py).
WALKED_IN = 90
#: The search sweep: a smooth move of MOVE_S between dwell points (near the head's 2 rad/s), DWELL_S at each.
MOVE_S, DWELL_S = 0.5, 0.7


def search_sweep(points: list[tuple[float, float]]):
    """The search behaviour's dwell points (pan, tilt) from the middle one out to each end and back, then still."""
    mid = len(points) // 2
    order = [*range(mid, len(points)), *range(len(points) - 2, -1, -1), *range(1, mid + 1)]
    dwells = [points[k] for k in order]

    def head(t_s: float) -> tuple[float, float]:
        k = int(t_s // (MOVE_S + DWELL_S))
        if k >= len(dwells) - 1:
            return dwells[-1]
        w = 0.5 - 0.5 * math.cos(math.pi * min((t_s - k * (MOVE_S + DWELL_S)) / MOVE_S, 1.0))
        (p0, t0), (p1, t1) = dwells[k], dwells[k + 1]
        return p0 + w * (p1 - p0), t0 + w * (t1 - t0)
    return head


SCENES = {
    "clean": {},
    "noisy_camera": {"noise_std": 8.0},
    "noisier_camera": {"noise_std": 16.0},
    # The person stands further off (2.4 m, not 1.3 m), so the light can be judged beside them.
    "light_drop": {"brightness": lambda i: 1.0 if i < DROP_FRAME else 0.6, "person_distance_m": 2.4},
    # At 1.3 m the person and the margin round them hide more than half the view: the light is not followed
    # (MIN_SEEN_FOR_LIGHT in human_search.py) and the memory restarts with the person in it, whatever the colours.
    "light_drop_close": {"brightness": lambda i: 1.0 if i < DROP_FRAME else 0.6},
    "dim": {"brightness": lambda i: 0.5},
    "panning_head": {"head": pan},
    # The search behaviour's sweep over the empty room (fast pans and tilts, 2-sub-frame motion blur), then
    # still while the person walks in, from 11 s (``--quick``: the sweep only).
    "search_sweep": {"blur_subframes": 2, "person_enter_s": 11.0},
    "distractor": {"distractor": True},
}
DROP_SCENES = ("light_drop", "light_drop_close")


def _learn_reduced(pipe: SensingPipeline) -> None:
    """The other reading of Fig. 3: the memory itself learnt from reduced frames (not only compared in them)."""
    search = pipe.human
    to_panorama = search._frame_on_panorama
    search._frame_on_panorama = lambda rgb: to_panorama(search.reduce(rgb))


#: name -> (sensing config overrides, patch of the pipeline or None)
VARIANTS = {
    "off": ({"colour_levels": 0}, None),
    # A control: with 16 levels the difference reads in steps of 16, so a true change of 17..31 is seen
    # now and then, from 32 always: a softer threshold. Is that all it does? Off with a lower threshold.
    "off, threshold 24": ({"colour_levels": 0, "difference_threshold": 24}, None),
    "32 levels": ({"colour_levels": 32}, None),
    "16 levels": ({"colour_levels": 16}, None),
    "8 levels": ({"colour_levels": 8}, None),
    "4 levels": ({"colour_levels": 4}, None),
    "8, memory reduced": ({"colour_levels": 8}, _learn_reduced),
}


class _Run:
    """One variant's pipeline over a scene, and its scores."""

    def __init__(self, sensing: dict, patch) -> None:
        cfg = load_config(overrides=[f"sensing.{k}={v}" for k, v in sensing.items()])
        self.pipe = SensingPipeline(cfg.sensing, cfg.ssga1, cfg.camera.hfov_deg)
        if patch is not None:
            patch(self.pipe)
        self.glove, self.human_ms, self.stray = GloveScore(), [], []
        self.frames, self.phantoms, self.person_ok, self.lost = 0, 0, [], 0

    def step(self, i: int, img: np.ndarray, truth: dict, drop: bool) -> None:
        r = self.pipe.process(CameraFrame(i, i / 30.0, img))
        self.frames += 1
        self.human_ms.append(r.stage_ms["human"])
        self.glove.add(r.hand.found, r.hand.u, r.hand.v, truth["glove"], truth.get("blue_object"))
        box = truth["person_bbox"]
        good = iou(r.human.bbox, box) >= 0.5
        self.phantoms += int(r.human.detected and not good)
        if box is not None and i >= WALKED_IN:
            self.person_ok.append(good)
        if drop and DROP_FRAME <= i < DROP_FRAME + DROP_WINDOW and box is not None:
            self.lost += int(not good)
        # Foreground where the person is not (outside their true box): what the room itself turned into.
        fg = self.pipe.human.foreground
        inside = 0
        if box is not None:
            x, y, w, h = (int(round(v)) for v in box)
            inside = int(fg[y:y + h, x:x + w].sum())
        self.stray.append((int(fg.sum()) - inside) / fg.size)

    def summary(self, drop: bool) -> dict:
        g = self.glove.summary()
        return {"phantoms": self.phantoms, "phantom_rate": self.phantoms / max(self.frames, 1),
                "person_iou50": float(np.mean(self.person_ok)) if self.person_ok else float("nan"),
                "stray_fg_pct": 100.0 * float(np.mean(self.stray)),
                "relearns": self.pipe.human.relearns, "lost_after_drop": self.lost if drop else None,
                "glove_found": g["found_rate"], "glove_median_px": g["median_px"],
                # The mean: a still view is checked every third frame only, so the times are bimodal.
                "human_ms": float(np.mean(self.human_ms)), "human_ms_median": float(np.median(self.human_ms))}


def run_scene(frames, drop: bool) -> dict:
    """Every variant on the same frames, in turn frame by frame, so the machine's load falls on all alike."""
    runs = {name: _Run(sensing, patch) for name, (sensing, patch) in VARIANTS.items()}
    order = list(runs.values())
    for i, img, truth in frames:
        for k in range(len(order)):
            order[(i + k) % len(order)].step(i, img, truth, drop)
    return {name: r.summary(drop) for name, r in runs.items()}


def reduction_cost_us(levels: int, reps: int = 2000) -> float:
    """The reduction alone on a 160x120 frame (us, median of ``reps``)."""
    reduce = ColourReduction(levels)
    img = np.random.default_rng(0).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        reduce(img)
        times.append(time.perf_counter() - t0)
    return 1e6 * float(np.median(times))


def _f(x: float, width: int, digits: int) -> str:
    """A figure for the table; "-" where there was nothing to measure (no person, no glove in the scene)."""
    return f"{x:{width}.{digits}f}" if np.isfinite(x) else f"{'-':>{width}}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=900, help="frames per scene (30 Hz; 900 = 30 s)")
    parser.add_argument("--quick", action="store_true", help="300 frames per scene")
    args = parser.parse_args(argv)
    if args.quick:
        args.frames = 300
    one_core()
    cfg = load_config()
    # The sweep's dwell points are the search behaviour's own ([search]).
    scenes = dict(SCENES, search_sweep=dict(SCENES["search_sweep"], head=search_sweep(sweep_points(cfg.search))))
    out: dict = {"frames": args.frames, "drop_frame": DROP_FRAME, "drop_window": DROP_WINDOW, "scenes": {}}
    print(f"colour reduction ablation (paper Fig. 3 B), {args.frames} frames per scene at 160x120, one core; "
          f"variants run in turn on each frame")
    print(f"{'scene':>16} {'variant':>17} | {'phantoms':>8} {'IoU>=.5':>7} {'stray %':>7} {'relearns':>8} "
          f"{'lost@drop':>9} | {'glove found':>11} {'median px':>9} | {'human ms':>8}")
    print(f"{'':>16} {'':>17} | {'':>8} {'':>7} {'':>7} {'':>8} {'':>9} | {'':>11} {'':>9} | {'(mean)':>8}")
    for name, options in scenes.items():
        frames = list(render_sequence(cfg.sim, args.frames, hfov_deg=cfg.camera.hfov_deg, **options))
        out["scenes"][name] = run_scene(frames, name in DROP_SCENES)
        for variant, r in out["scenes"][name].items():
            lost = "-" if r["lost_after_drop"] is None else str(r["lost_after_drop"])
            print(f"{name:>16} {variant:>17} | {r['phantoms']:8d} {_f(r['person_iou50'], 7, 3)} "
                  f"{r['stray_fg_pct']:7.2f} {r['relearns']:8d} {lost:>9} | {_f(r['glove_found'], 11, 3)} "
                  f"{_f(r['glove_median_px'], 9, 2)} | {r['human_ms']:8.3f}")
    levels = cfg.sensing.colour_levels if cfg.sensing.colour_levels not in (0, 256) else 32
    out["reduction_us"] = reduction_cost_us(levels)
    print(f"\nthe reduction alone (cv2.LUT, 160x120x3, {levels} levels): {out['reduction_us']:.1f} us per image "
          f"(twice per frame: the frame and the memory)")
    write_json(RESULTS, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
