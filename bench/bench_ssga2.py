"""Benchmark: SSGA-2 against CMA-ES and random search on seeded reachable target paths.

Run ``python -m bench.bench_ssga2`` (or ``--quick``). Prints a table and writes
``bench/results/ssga2.json``. All methods start from the neutral trajectory (a fresh SOM
node), respect the joint limits and get the same evaluation budget of eq. (7).
"""
from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from common.config.learning import Ssga2Config  # noqa: E402
from common.joints import arm_limits  # noqa: E402
from motion_cpu.planning.fitness import TrajectoryFitness  # noqa: E402
from motion_cpu.planning.targets import reachable_path  # noqa: E402
from motion_cpu.planning.ssga2 import neutral_trajectory, plan  # noqa: E402
from bench.report import write_json  # noqa: E402

ARM = "right"
RESULTS = ROOT / "bench" / "results" / "ssga2.json"


def run_ssga2(targets: np.ndarray, seed: int, budget: int) -> np.ndarray:
    """SSGA-2 with its defaults (population 200)."""
    return plan(targets, ARM, seed=seed, evaluations=budget).trajectory_rad


def run_cma(targets: np.ndarray, seed: int, budget: int, sigma0: float = 0.1) -> np.ndarray:
    """CMA-ES (``cma`` package) on the 4m joint angles, with the joint limits as box bounds."""
    import cma

    fitness = TrajectoryFitness(targets, ARM, Ssga2Config().eta)
    m = len(targets)
    lo, hi = arm_limits(ARM)
    x0 = np.clip(neutral_trajectory(ARM, m), lo + 1e-6, hi - 1e-6).ravel()
    opts = {"seed": seed + 1, "maxfevals": budget, "bounds": [np.tile(lo, m).tolist(), np.tile(hi, m).tolist()],
            "verbose": -9, "tolfun": 0.0, "tolx": 0.0, "tolfunhist": 0.0, "tolstagnation": 10**9}
    es = cma.CMAEvolutionStrategy(x0, sigma0, opts)
    best, best_f, used = x0, np.inf, 0
    while used < budget:
        xs = es.ask()
        cands = np.clip(np.array(xs), np.tile(lo, m), np.tile(hi, m))
        f = fitness(cands[: budget - used].reshape(-1, m, 4))
        used += len(f)
        i = int(np.argmin(f))
        if f[i] < best_f:
            best, best_f = cands[i], float(f[i])
        if len(f) < len(xs) or es.stop():
            break  # the budget ends inside a generation: keep the best seen
        es.tell(xs, f.tolist())
    return best.reshape(m, 4)


def run_random(targets: np.ndarray, seed: int, budget: int) -> np.ndarray:
    """Uniform random trajectories within the joint limits; keep the best."""
    fitness = TrajectoryFitness(targets, ARM, Ssga2Config().eta)
    rng = np.random.default_rng(seed)
    lo, hi = arm_limits(ARM)
    best, best_f, used = None, np.inf, 0
    while used < budget:
        b = min(1000, budget - used)
        cands = rng.uniform(lo, hi, size=(b, len(targets), 4))
        f = fitness(cands)
        used += b
        i = int(np.argmin(f))
        if f[i] < best_f:
            best, best_f = cands[i], float(f[i])
    return best


METHODS = {"ssga2": run_ssga2, "cma-es": run_cma, "random": run_random}


def main(argv: list[str] | None = None) -> dict:
    """Run every method on every problem and budget; print the table, write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5 problems, budgets 1000 and 5000")
    ap.add_argument("--problems", type=int, default=20)
    ap.add_argument("--budgets", type=int, nargs="+", default=[1000, 5000, 20000])
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    problems, budgets = (5, [1000, 5000]) if args.quick else (args.problems, args.budgets)
    m = Ssga2Config().intermediate_points
    paths = [reachable_path(ARM, m, np.random.default_rng(1000 + i))[1] for i in range(problems)]
    eta = Ssga2Config().eta
    rows = []
    for budget in budgets:
        for name in args.methods:
            fits, errs, times = [], [], []
            for i, targets in enumerate(paths):
                t0 = time.perf_counter()
                traj = METHODS[name](targets, i, budget)
                times.append(time.perf_counter() - t0)
                fitness = TrajectoryFitness(targets, ARM, eta)
                fits.append(float(fitness(traj[None])[0]))
                errs.append(float(np.mean(fitness.errors_m(traj))) * 1000.0)
            rows.append({"method": name, "evaluations": budget, "problems": problems,
                         "fitness_median": float(np.median(fits)), "error_mm_median": float(np.median(errs)),
                         "error_mm_mean": float(np.mean(errs)), "error_mm_max": float(np.max(errs)),
                         "time_ms_median": 1000.0 * float(np.median(times)),
                         "fitness": fits, "error_mm": errs})
            print(f"  done {name} @ {budget}", file=sys.stderr, flush=True)
    header = f"{'method':<8} {'evals':>6} {'fitness':>9} {'err mm med':>10} {'err mm mean':>11} {'err mm max':>10} {'time ms':>8}"
    print(f"SSGA-2 benchmark: {problems} reachable paths, m={m}, eta={eta}, arm={ARM}, medians over problems")
    print(header)
    for r in rows:
        print(f"{r['method']:<8} {r['evaluations']:>6} {r['fitness_median']:>9.4f} {r['error_mm_median']:>10.3f} "
              f"{r['error_mm_mean']:>11.3f} {r['error_mm_max']:>10.3f} {r['time_ms_median']:>8.1f}")
    out = {"problems": problems, "m": m, "eta": eta, "arm": ARM, "python": platform.python_version(),
           "machine": platform.machine(), "rows": rows}
    write_json(args.out, out)
    return out


if __name__ == "__main__":
    main()
