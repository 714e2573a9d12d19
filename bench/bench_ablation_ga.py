"""Ablation of SSGA-2's GA phase: where does evolution beat local search from random starts?

Run ``python -m bench.bench_ablation_ga`` (or ``--quick``). Prints one table and writes
``bench/results/ablation_ga.json``. Every variant gets the same evaluation budget of eq. (7)
(an analytic Jacobian counts as ``JACOBIAN_COST_EVALS``) and starts from the neutral
trajectory (a fresh SOM node), on five families of targets, seeded:

- ``reachable``: smooth random joint trajectories' FK (``targets.reachable_path``, m = 10);
- ``gestures``: the sim library's gestures through ``gesture_targets`` (m and the times from
  the gesture, 14-40 configurations), as a trial plans them;
- ``out-of-reach``: reachable paths scaled 2x about their centre and moved 8 cm forward, so
  part of each lies beyond the arm (the best plan leaves some targets off);
- ``joint-limits``: trajectories driven past the joint limits and clipped, so the exact
  solution rides on the limits for part of the path;
- ``elbow-flip``: trajectories far from the neutral pose (upper-arm yaw near +-1.2 rad, elbow
  bent 1.5-2.4 rad, arm raised): the redundant yaw lets the hand reach most targets in two
  ways, and the one near neutral fits the path worse.

Variants: ``ssga2`` as configured (``ga_share`` of the budget to eq. 6 + the steady-state
loop, then the local search); ``ssga2 ga=S`` with another share; ``random+local`` (the loop
replaced by eq.-6 draws, same selection) and ``uniform+local`` (children uniform within the
limits), both then the same local search: local search from random starts at equal evaluations.
"""
from __future__ import annotations

import argparse
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench.bench_ablation_ssga2 import random_sampling, uniform_sampling  # noqa: E402
from bench.report import write_json  # noqa: E402
from common.config.learning import Ssga2Config  # noqa: E402
from common.joints import arm_limits  # noqa: E402
from evaluation.synthetic_gestures import HandVariation, library_shapes, shape_dataset  # noqa: E402
from motion_cpu.planning import kinematics, ssga2  # noqa: E402
from motion_cpu.planning.fitness import TrajectoryFitness  # noqa: E402
from motion_cpu.planning.targets import gesture_targets, reachable_path  # noqa: E402

ARM = "right"
RESULTS = ROOT / "bench" / "results" / "ablation_ga.json"
#: Short names of the Ssga2Config keys a variant may set ("ssga2 ga=0.05,u=0").
SHORT = {"ga": "ga_share", "u": "init_uniform_share", "r": "max_local_rounds", "k": "local_starts",
         "it": "local_iterations", "pop": "population", "us": "uniform_starts"}
FAMILIES = ("reachable", "gestures", "out-of-reach", "joint-limits", "elbow-flip")


def _trajectory(rng: np.random.Generator, m: int, lo_mid, hi_mid, amplitude_rad: float) -> np.ndarray:
    """A smooth joint trajectory (m, 4) around a middle pose drawn in [lo_mid, hi_mid], clipped to the limits."""
    lo, hi = arm_limits(ARM)
    mid = rng.uniform(lo_mid, hi_mid)
    s = np.linspace(0.0, 1.0, m)[:, None]
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(2, 4))
    amp = rng.uniform(0.3, 1.0, size=(2, 4)) * amplitude_rad
    traj = mid + amp[0] * np.sin(2.0 * np.pi * s + phase[0]) + 0.5 * amp[1] * np.sin(4.0 * np.pi * s + phase[1])
    return np.clip(traj, lo, hi)


def problems(family: str, count: int) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """``count`` seeded (targets (m, 3), times (m,) or None) of one family."""
    out = []
    if family == "gestures":
        paths, _ = shape_dataset(library_shapes(), -(-count // 7), 0, HandVariation())
        for p in paths[:count]:
            out.append(gesture_targets(p, np.arange(len(p)) / 30.0, ARM, config=Ssga2Config()))
        return out
    lo, hi = arm_limits(ARM)
    for i in range(count):
        rng = np.random.default_rng(7000 + i)
        if family == "reachable":
            targets = reachable_path(ARM, 10, rng)[1]
        elif family == "out-of-reach":
            t = reachable_path(ARM, 10, rng)[1]
            targets = t.mean(axis=0) + 2.0 * (t - t.mean(axis=0)) + np.array([0.08, 0.0, 0.0])
        elif family == "joint-limits":
            # Middle poses within 0.3 rad of a limit on every joint, swings that cross it: clipped.
            near_hi = rng.random(4) < 0.5
            mid_lo = np.where(near_hi, hi - 0.3, lo)
            mid_hi = np.where(near_hi, hi, lo + 0.3)
            targets = kinematics.forward(ARM, _trajectory(rng, 10, mid_lo, mid_hi, 0.8))
        elif family == "elbow-flip":
            sign = rng.choice([-1.0, 1.0])
            yaw = sorted([sign * 1.0, sign * 1.45])
            targets = kinematics.forward(ARM, _trajectory(rng, 10, [1.2, 0.2, yaw[0], 1.5], [2.6, 1.5, yaw[1], 2.4], 0.3))
        else:
            raise ValueError(family)
        out.append((targets, None))
    return out


def run(variant: str, targets: np.ndarray, times_s, seed: int, budget: int, cfg: Ssga2Config) -> ssga2.PlanResult:
    """One variant on one problem from the neutral trajectory."""
    if variant == "ssga2":
        return ssga2.plan(targets, ARM, seed=seed, evaluations=budget, population=cfg.population, config=cfg,
                          times_s=times_s)
    if variant.startswith("ssga2 "):
        c = replace(cfg, **{SHORT[k]: type(getattr(cfg, SHORT[k]))(v)
                            for k, v in (kv.split("=") for kv in variant.split()[1].split(","))})
        return ssga2.plan(targets, ARM, seed=seed, evaluations=budget, population=c.population, config=c,
                          times_s=times_s)
    if variant == "before":  # eq. 6 alone, local rounds until every target is reached or the budget is spent
        c = replace(cfg, init_uniform_share=0.0, max_local_rounds=1000)
        return ssga2.plan(targets, ARM, seed=seed, evaluations=budget, population=c.population, config=c,
                          times_s=times_s)
    evolve = {"random+local": random_sampling, "uniform+local": uniform_sampling}[variant]
    fitness = TrajectoryFitness(targets, ARM, cfg.eta)
    init = ssga2.neutral_trajectory(ARM, len(targets))
    return ssga2.search_trajectory(fitness, init, np.random.default_rng(seed), budget, cfg.population, cfg,
                                   evolve=evolve)


def main(argv: list[str] | None = None) -> dict:
    """Every variant on every family at each budget: print the table, write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="6 problems per family, budget 5000 only")
    ap.add_argument("--problems", type=int, default=20)
    ap.add_argument("--budgets", type=int, nargs="+", default=[Ssga2Config().evaluations])
    ap.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES)
    ap.add_argument("--variants", nargs="+",
                    default=["before", "ssga2", "ssga2 u=0", "ssga2 ga=0.05", "ssga2 ga=0.4", "random+local",
                             "uniform+local"],
                    help='"ssga2" as configured, "ssga2 ga=S,u=U,r=R,k=K,it=I,pop=P" with keys changed, '
                         '"before", "random+local", "uniform+local"')
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    count = 6 if args.quick else args.problems
    cfg = Ssga2Config()
    variants = args.variants
    ssga2.plan(reachable_path(ARM, 10, np.random.default_rng(0))[1], ARM)  # URDF parse outside the timings
    rows = []
    for family in args.families:
        probs = problems(family, count)
        for budget in args.budgets:
            results = {v: [] for v in variants}
            times = {v: [] for v in variants}
            for v in variants:
                for i, (targets, times_s) in enumerate(probs):
                    t0 = time.process_time()
                    results[v].append(run(v, targets, times_s, i, budget, cfg))
                    times[v].append(time.process_time() - t0)
            best = np.min([[r.fitness for r in results[v]] for v in variants], axis=0)
            for v in variants:
                f = np.array([r.fitness for r in results[v]])
                err = np.array([r.mean_error_m for r in results[v]]) * 1000.0
                rows.append({"family": family, "variant": v, "evaluations": budget, "problems": len(probs),
                             "m_median": float(np.median([len(t) for t, _ in probs])),
                             "fitness_median": float(np.median(f)), "fitness_worst": float(np.max(f)),
                             "excess_median": float(np.median(f / best - 1.0)),
                             "excess_worst": float(np.max(f / best - 1.0)),
                             "worse_1pct": int(np.sum(f > 1.01 * best)),
                             "ga_fitness_median": float(np.median([r.ga_fitness for r in results[v]])),
                             "error_mm_median": float(np.median(err)), "error_mm_worst": float(np.max(err)),
                             "evaluations_used_median": float(np.median([r.evaluations for r in results[v]])),
                             "time_ms_median": 1000.0 * float(np.median(times[v])),
                             "fitness": f.tolist()})
            print(f"  done {family} @ {budget}", file=sys.stderr, flush=True)
    print(f"SSGA-2 GA-phase ablation: {count} problems per family, arm={ARM}, from the neutral trajectory, "
          f"equal budgets; ga_share {cfg.ga_share:g}, population {cfg.population}, local_starts {cfg.local_starts}")
    print("excess: fitness over the best variant on the same problem; >1%: problems more than 1 % worse than it")
    print(f"{'family':<13} {'variant':<18} {'budget':>6} {'m':>3} {'used':>5} {'GA-phase f':>10} {'f med':>8} "
          f"{'f worst':>8} {'excess med':>10} {'excess max':>10} {'>1%':>4} {'err mm med':>10} {'err mm max':>10} "
          f"{'ms':>6}")
    for r in rows:
        print(f"{r['family']:<13} {r['variant']:<18} {r['evaluations']:>6} {r['m_median']:>3.0f} "
              f"{r['evaluations_used_median']:>5.0f} {r['ga_fitness_median']:>10.4f} {r['fitness_median']:>8.5f} "
              f"{r['fitness_worst']:>8.5f} {100 * r['excess_median']:>9.2f}% {100 * r['excess_worst']:>9.2f}% "
              f"{r['worse_1pct']:>4} {r['error_mm_median']:>10.4f} {r['error_mm_worst']:>10.4f} "
              f"{r['time_ms_median']:>6.1f}")
    out = {"problems": count, "arm": ARM, "python": platform.python_version(), "ga_share": cfg.ga_share,
           "rows": rows}
    write_json(args.out, out)
    return out


if __name__ == "__main__":
    main()
