"""SSGA-1 ablation: evolution vs random sampling vs no GA (the glove blob's centroid), at equal evaluations, per scene.

Run ``python bench/bench_ablation_ssga1.py [--frames N]``: prints a table, writes bench/results/ablation_ssga1.json.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench.report import write_json  # noqa: E402
from common.config import load_config  # noqa: E402
from common.config.perception import Ssga1Config  # noqa: E402
from common.messages import CameraFrame  # noqa: E402
from evaluation.tracking import GloveScore, track_disc  # noqa: E402
from sensing_cpu.pipeline import SensingPipeline  # noqa: E402
from sensing_cpu.ssga1 import Match, Ssga1  # noqa: E402
from sim.frames import render_sequence  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "ablation_ssga1.json"
SCENES = {
    "clean": {},
    "blue_object": {"blue_object": True},
    "passer": {"passer": True},
    "fast_blur": {"blur_subframes": 5, "gesture_duration_s": 1.2},
    "half_occluded": {"occlude": lambda i: (i // 6) % 4 == 1},
    # Where the paper's template matching matters (docs/sensing.md): a second blue ball tracing the glove's
    # path 0.5 s behind it, touching and merging with it; and a noisy camera (speckle in the glove mask).
    "blue_follower": {"blue_follower": True},
    "noisy_camera": {"noise_std": 15.0},
}


def random_sampling(ga: Ssga1) -> None:
    """Same budget, no evolution: every frame a fresh population of templates on random glove pixels."""
    search = ga.search

    def fresh(*args, **kw):
        ga.reset()
        return search(*args, **kw)
    ga.cfg.immigrants = 1.0
    ga.search = fresh


def centroid_only(ga: Ssga1) -> None:
    """No GA: the centroid of the glove pixels in the search window, the template size from their count."""
    def centroid(mask, ii, region, refine_scale=1.3):
        x0, y0, x1, y1 = region
        m = cv2.moments(mask[y0:y1, x0:x1], binaryImage=True)
        if m["m00"] <= 0:
            return None
        r = float(np.sqrt(m["m00"]) / 2)
        u, v = x0 + m["m10"] / m["m00"] + 0.5, y0 + m["m01"] / m["m00"] + 0.5
        return Match(u, v, r, 1.0, int(m["m00"]), 0)
    ga.search = centroid


VARIANTS = {"evolution": None, "random": random_sampling, "centroid": centroid_only}


def run(frames, variant: str, seed: int) -> dict:
    cfg = load_config(overrides=[f"ssga1.seed={seed}"])
    pipe = SensingPipeline(cfg.sensing, cfg.ssga1, cfg.camera.hfov_deg)
    score = GloveScore()
    for i, img, truth in frames:
        hand = pipe._tracker_for(img.shape[1], img.shape[0])
        if VARIANTS[variant] and not getattr(hand, "_ablated", False):
            VARIANTS[variant](hand.ga)
            hand._ablated = True
        r = pipe.process(CameraFrame(i, i / 30.0, img))
        score.add(r.hand.found, r.hand.u, r.hand.v, truth["glove"], truth.get("blue_object"))
    return score.summary()


#: The template itself: a disc tracked along a circle, at the paper's budget and a small one, with and without speckle.
DISC_CONDITIONS = {
    "paper budget": ({}, 0.0),
    "paper budget, 2% speckle": ({}, 0.02),
    "100 evals, 2% speckle": ({"evaluations_per_frame": 100, "population": 40, "batch": 20}, 0.02),
}


def disc_table(seeds: int) -> dict:
    """Template centre and size errors and the refined output's p95, evolution against random sampling."""
    out = {}
    print(f"\n{'disc (synthetic)':>26} {'variant':>10} | {'template px':>11} {'size px':>8} {'output p95 px':>13}")
    for name, (cfg, speckle) in DISC_CONDITIONS.items():
        out[name] = {}
        for variant, random_sampling in (("evolution", False), ("random", True)):
            runs = []
            for seed in range(seeds):
                c = Ssga1Config(seed=seed, immigrants=1.0 if random_sampling else 0.2, **cfg)
                runs.append(track_disc(Ssga1(c, 1.6, 20.0), seed, speckle, random_sampling))
            mean = {k: float(np.mean([r[k] for r in runs])) for k in runs[0]}
            out[name][variant] = mean
            print(f"{name:>26} {variant:>10} | {mean['template_px']:11.2f} {mean['size_px']:8.2f} "
                  f"{mean['out_p95_px']:13.2f}")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=600, help="frames per scene (30 Hz)")
    parser.add_argument("--seeds", type=int, default=2)
    args = parser.parse_args(argv)
    cfg = load_config()
    sim = cfg.sim
    out: dict = {"frames": args.frames, "seeds": args.seeds, "scenes": {}}
    print(f"SSGA-1 ablation, {args.frames} frames per scene, {args.seeds} seeds (figures: mean over seeds)")
    print(f"{'scene':>14} {'variant':>10} | {'median px':>9} {'p95 px':>8} {'found|vis':>9} {'false|abs':>9}")
    for name, options in SCENES.items():
        frames = list(render_sequence(sim, args.frames, hfov_deg=cfg.camera.hfov_deg, **options))
        out["scenes"][name] = {}
        for variant in VARIANTS:
            runs = [run(frames, variant, seed) for seed in range(args.seeds)]
            mean = {k: float(np.mean([r[k] for r in runs])) for k in ("median_px", "p95_px", "found_rate", "false_rate")}
            out["scenes"][name][variant] = mean
            print(f"{name:>14} {variant:>10} | {mean['median_px']:9.2f} {mean['p95_px']:8.2f} "
                  f"{mean['found_rate']:9.3f} {mean['false_rate']:9.3f}")
    out["disc"] = disc_table(max(args.seeds, 4))
    write_json(RESULTS, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
