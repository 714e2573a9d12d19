"""The trial loop: each library gesture shown 5 times, learned as the robot learns it under ``auto``.

The first showing is imitation's trial (a new SOM node, SSGA-2 from the neutral pose); each repetition
is interaction's background refinement of the node it answered with (``learner.trial(...,
known_only=True)``: the SOM's step for that node, SSGA-2 from the node's best trajectory, eq. 6, one
knowledge-base transaction that keeps the better of old and new). Offline: the learner and a
knowledge base in-process, no processes. Repetitions differ as people's do
(``evaluation.synthetic_gestures.gesture_dataset``: speed and size +-20 %, 10 px offset, 1 px noise).

Per repetition: the reproduction's fidelity (``evaluation.fidelity``: Procrustes disparity and timing
error of the trial's plan as the player times it, against this repetition), the trial's fitness and
size-free score, the node's stored score after it; and for each repetition after the first, the
evaluations a warm start (eq. 6, from the node's previous best) needs to reach the final fitness of a
cold start (the neutral pose) on the same targets with the same seed, within ``REACH_TOLERANCE``.

A last part measures what a refinement planning in its own thread does to a 100 Hz loop in the same
process (the motion process's GIL switch interval): the tick lateness without and with it.

Run: ``python bench/bench_repetition.py [--quick] [--repetitions N]``.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO)]

from bench.report import RESULTS_DIR, percentile, write_json  # noqa: E402
from common.can.io import FixedRateLoop  # noqa: E402
from common.config import Config  # noqa: E402
from evaluation.fidelity import compare_paths  # noqa: E402
from evaluation.synthetic_gestures import gesture_dataset  # noqa: E402
from motion_cpu.learning.knowledge_base import KnowledgeBase  # noqa: E402
from motion_cpu.learning.learner import ImitationLearner  # noqa: E402
from motion_cpu.learning.segmentation import Gesture  # noqa: E402
from motion_cpu.planning import kinematics, ssga2  # noqa: E402
from motion_cpu.planning.clip import Clip  # noqa: E402
from motion_cpu.planning import placement  # noqa: E402
from motion_cpu.planning.targets import gesture_targets  # noqa: E402
from motion_cpu.planning.timing import time_clip  # noqa: E402
from sim.gesture_library import GESTURE_NAMES  # noqa: E402

ARM = "right"
RATE_HZ = 30.0
PLAYBACK_HZ = 100.0
#: A warm start "reaches" the cold start's final fitness once its best is within this fraction of it.
REACH_TOLERANCE = 0.01
#: The motion process's GIL switch interval (motion_cpu/main.py).
SWITCH_INTERVAL_S = 0.0002


def repetition(name: str, seed: int) -> Gesture:
    """One person's showing of a library gesture at 30 Hz."""
    paths, _ = gesture_dataset(repetitions=1, seed=seed, names=(name,))
    path = paths[0]
    return Gesture(path, np.arange(len(path)) / RATE_HZ, 0, len(path) - 1)


def fidelity(gesture: Gesture, trajectory_rad: np.ndarray, times_s: np.ndarray | None):
    """The plan as the player times it (TOPP-RA against the limits), forward kinematics, against the glove path."""
    clip = time_clip(Clip.of(ARM, trajectory_rad, times_s, gesture.duration_s)).clip
    ts = np.arange(0.0, clip.duration_s + 1e-9, 1.0 / PLAYBACK_HZ)
    xyz = kinematics.forward(ARM, np.array([clip.at(t) for t in ts]))
    return compare_paths(gesture.path_uv, gesture.timestamps_s - gesture.timestamps_s[0], xyz, ts, ARM)


def reach_evaluations(history: np.ndarray, goal: float) -> int | None:
    """The evaluations after which the best fitness first came within REACH_TOLERANCE of ``goal`` (None: never)."""
    h = np.asarray(history, dtype=float).reshape(-1, 2)
    hit = np.flatnonzero(h[:, 1] <= goal * (1.0 + REACH_TOLERANCE) + 1e-12)
    return int(h[hit[0], 0]) if len(hit) else None


def warm_against_cold(cfg: Config, gesture: Gesture, previous, scale: float, seed: int) -> dict:
    """On this repetition's targets (as the trial fitted them): a cold start's final fitness and evaluations,
    and the evaluations a warm start from the node's previous best needs to reach it."""
    s2 = cfg.ssga2
    targets, times_s = gesture_targets(gesture.path_uv, gesture.timestamps_s, ARM, config=s2)
    centre = targets.mean(axis=0)
    goal = centre + scale * (targets - centre)
    warm_init = ssga2.resample_trajectory(previous.trajectory_rad, previous.times_s, times_s)
    if s2.place_for_tempo:  # where the node's best was drawn, as the trial plans it (it may have been moved)
        goal = placement.where_drawn(ARM, warm_init, goal, s2.target_plane_x_m, s2.reach_margin_m)
    runs = {}
    for label, initial, config in (("cold", None, s2), ("warm", warm_init, s2),
                                   ("warm_short", warm_init, replace(s2, warm_ga_share=s2.ga_share))):
        t0 = time.perf_counter()
        res = ssga2.plan(goal, ARM, initial=initial, seed=seed, evaluations=s2.evaluations,
                         population=s2.population, config=config, times_s=times_s)
        runs[label] = (res, (time.perf_counter() - t0) * 1e3)
    cold, warm, short = runs["cold"][0], runs["warm"][0], runs["warm_short"][0]
    reach, reach_short = reach_evaluations(warm.history, cold.fitness), reach_evaluations(short.history, cold.fitness)
    return {"cold_fitness": cold.fitness, "cold_evaluations": int(cold.evaluations), "cold_ms": runs["cold"][1],
            "cold_first_best": float(cold.history[0, 1]), "warm_first_best": float(warm.history[0, 1]),
            "warm_fitness": warm.fitness, "warm_evaluations": int(warm.evaluations), "warm_ms": runs["warm"][1],
            "warm_to_reach_cold": reach,
            "ratio": None if reach is None else reach / max(1, int(cold.evaluations)),
            "short_fitness": short.fitness, "short_to_reach_cold": reach_short,
            "short_ratio": None if reach_short is None else reach_short / max(1, int(cold.evaluations))}


def trial_loop(cfg: Config, names: tuple[str, ...], repetitions: int) -> list[dict]:
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp, KnowledgeBase(tmp, "kb.db") as kb:
        learner = ImitationLearner(cfg, kb, (cfg.segmentation.image_width_px, cfg.segmentation.image_height_px))
        for g, name in enumerate(names):
            node = None
            for k in range(repetitions):
                gesture = repetition(name, 1000 * g + k)
                previous = None if node is None else kb.node(node)
                seed = learner.next_seed
                t0 = time.perf_counter()
                result = learner.trial(gesture, ARM, known_only=k > 0)
                trial_ms = (time.perf_counter() - t0) * 1e3
                row = {"gesture": name, "repetition": k + 1, "source": "imitation" if k == 0 else "refine"}
                if result is None:
                    row["note"] = "not learned: the SOM takes it for a new gesture"
                    rows.append(row)
                    continue
                node = result.node if node is None else node
                plan = result.plan
                fid = fidelity(gesture, plan.trajectory_rad, plan.times_s)
                stored = kb.node(result.node)
                row.update({"node": result.node, "new": result.is_new, "warm_start": result.warm_start,
                            "disparity": fid.disparity, "timing_error": fid.timing_error,
                            "fitness": plan.fitness, "score": result.score, "best_score": result.best_score,
                            "kept": bool(stored is not None and np.array_equal(stored.trajectory_rad,
                                                                               plan.trajectory_rad)),
                            "evaluations": int(plan.evaluations), "trial_ms": trial_ms, "scale": result.scale})
                if previous is not None and result.node == node and previous.arm == ARM:
                    row.update(warm_against_cold(cfg, gesture, previous, result.scale, seed))
                rows.append(row)
                print(_line(row), flush=True)
    return rows


def _f(x, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


HEADER = ("| gesture | rep | trial | node | disparity | timing error | fitness | score | stored score | kept "
          "| evaluations | cold: evaluations, fitness | warm: evaluations to reach it | ratio "
          "| warm with the cold start's GA share: ratio |")


def _line(r: dict) -> str:
    if "node" not in r:
        return f"| {r['gesture']} | {r['repetition']} | {r['source']} | {r.get('note')} |"
    cold = (f"{r['cold_evaluations']}, {r['cold_fitness']:.5f}" if "cold_evaluations" in r else "-")
    return (f"| {r['gesture']} | {r['repetition']} | {r['source']}{' (warm)' if r['warm_start'] else ''} "
            f"| {r['node']} | {r['disparity']:.4f} | {r['timing_error']:.3f} | {r['fitness']:.5f} "
            f"| {_f(r['score'], '.6f')} | {_f(r['best_score'], '.6f')} | {'yes' if r['kept'] else 'no'} "
            f"| {r['evaluations']} | {cold} | {_f(r.get('warm_to_reach_cold'), 'd') if 'cold_evaluations' in r else '-'} "
            f"| {_f(r.get('ratio'), '.2f')} | {_f(r.get('short_ratio'), '.2f')} |")


def loop_lateness(cfg: Config, seconds: float, where: str | None) -> dict:
    """Tick lateness (ms) of a 100 Hz loop (a small numpy step per tick, as the command loop's) while,
    optionally, refinements run back to back in another thread, planning there (``where = "thread"``) or in
    the planning process (``"process"``, as the gesture worker runs them)."""
    from motion_cpu.learning.planning_process import PlanningProcess
    with_refinement = where is not None
    planning = PlanningProcess() if where == "process" else None
    stop, busy = threading.Event(), threading.Event()
    late: list[float] = []
    planned = [0]

    def refine_forever() -> None:
        with tempfile.TemporaryDirectory() as tmp, KnowledgeBase(tmp, "kb.db") as kb:
            learner = ImitationLearner(cfg, kb, (cfg.segmentation.image_width_px, cfg.segmentation.image_height_px))
            learner.trial(repetition("circle_cw", 0), ARM)
            if planning is not None:
                planning.run(os.getpid)  # started and warm before the measurement
            busy.set()
            k = 1
            while not stop.is_set():
                learner.trial(repetition("circle_cw", k), ARM, known_only=True,
                              run_plan=None if planning is None else planning.run)
                planned[0] += 1
                k += 1

    worker = threading.Thread(target=refine_forever, daemon=True) if with_refinement else None
    if worker:
        worker.start()
        busy.wait(60.0)
    a = np.random.default_rng(0).normal(size=(12, 12))
    end = time.monotonic() + seconds
    loop = FixedRateLoop(100.0, stop)
    for now in loop:
        late.append((now - loop.scheduled_s) * 1e3)
        np.tanh(a @ a)  # the tick's own work
        if now > end:
            stop.set()
    if worker:
        worker.join(30.0)
    if planning is not None:
        planning.close()
    late = late[1:]
    return {"refinement": where or "none", "ticks": len(late), "refinements_planned": planned[0],
            "p50_ms": statistics.median(late), "p99_ms": percentile(late, 0.99), "max_ms": max(late)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="three gestures, 3 repetitions, 3 s of loop")
    ap.add_argument("--repetitions", type=int, default=5)
    ap.add_argument("--loop-rounds", type=int, default=3, help="rounds of the loop measurement, interleaved")
    args = ap.parse_args()
    cfg = Config()
    names = GESTURE_NAMES[:3] if args.quick else GESTURE_NAMES
    reps = 3 if args.quick else args.repetitions
    print(HEADER)
    print("|" + "---|" * (HEADER.count("|") - 1))
    rows = trial_loop(cfg, names, reps)
    ratios = [r["ratio"] for r in rows if "cold_evaluations" in r]
    reached = [x for x in ratios if x is not None]
    short = [r["short_ratio"] for r in rows if r.get("short_ratio") is not None]
    summary = {"repetitions_compared": len(ratios), "reached": len(reached),
               "ratio_median": statistics.median(reached) if reached else None,
               "ratio_max": max(reached) if reached else None,
               "goal": "a warm start reaches the cold start's final fitness in <= 1/2 of its evaluations",
               "met": len(reached) == len(ratios) and bool(reached) and statistics.median(reached) <= 0.5,
               f"warm_with_ga_share_{cfg.ssga2.ga_share}": {"reached": len(short),
                                             "ratio_median": statistics.median(short) if short else None,
                                             "ratio_max": max(short) if short else None}}
    print(f"\nwarm start (eq. 6) against cold: reached the cold start's final fitness (within "
          f"{REACH_TOLERANCE:.0%}) in {len(reached)} of {len(ratios)} repetitions; evaluations needed / the cold "
          f"start's: median {_f(summary['ratio_median'], '.2f')}, max {_f(summary['ratio_max'], '.2f')}; with a GA "
          f"phase of {cfg.ssga2.ga_share} of the budget for warm starts too (as cold): {len(short)} of {len(ratios)} reached, median "
          f"{_f(statistics.median(short) if short else None, '.2f')}, max {_f(max(short) if short else None, '.2f')}")
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    seconds = 3.0 if args.quick else 10.0
    # Interleaved rounds: the machine's other load changes within minutes.
    loops = [loop_lateness(cfg, seconds, where) for _ in range(1 if args.quick else args.loop_rounds)
             for where in (None, "thread", "process")]
    print("\n| 100 Hz loop in the same process | ticks | p50 ms | p99 ms | max ms | refinements planned meanwhile |")
    print("|---|---|---|---|---|---|")
    for r in loops:
        label = {"none": "alone", "thread": "refinements planning in a thread",
                 "process": "refinements planning in the planning process"}[r["refinement"]]
        print(f"| {label} | {r['ticks']} | {r['p50_ms']:.2f} "
              f"| {r['p99_ms']:.2f} | {r['max_ms']:.2f} | {r['refinements_planned']} |")
    write_json(RESULTS_DIR / "repetition.json", {"config": {"evaluations": cfg.ssga2.evaluations,
                                                            "population": cfg.ssga2.population,
                                                            "reach_tolerance": REACH_TOLERANCE,
                                                            "repetitions": reps, "gestures": list(names)},
                                                 "rows": rows, "warm_vs_cold": summary, "loop_lateness": loops})
    return 0


if __name__ == "__main__":
    sys.exit(main())
