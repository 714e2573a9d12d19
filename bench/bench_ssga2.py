"""Benchmark: SSGA-2 against CMA-ES, scipy least squares and random search on reachable paths.

Run ``python -m bench.bench_ssga2`` (or ``--quick``). Prints one table and writes
``bench/results/ssga2.json``. All methods start from the neutral trajectory (a fresh SOM
node) and respect the joint limits. Two comparisons side by side: the same evaluation
budget of eq. (7) (every call of a trajectory counts, a finite-difference column too; an
analytic Jacobian counts as ``JACOBIAN_COST_EVALS``), and the same time (each rival gets, per
path, the time SSGA-2 took there at the default budget). Times are the process's CPU time.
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
from motion_cpu.planning import kinematics  # noqa: E402
from motion_cpu.planning.fitness import TrajectoryFitness  # noqa: E402
from motion_cpu.planning.targets import reachable_path  # noqa: E402
from motion_cpu.planning.ssga2 import neutral_trajectory, plan  # noqa: E402
from bench.report import write_json  # noqa: E402

ARM = "right"
#: Time is this process's CPU time: on a shared machine wall-clock time mostly measures the others' load.
_clock = time.process_time
RESULTS = ROOT / "bench" / "results" / "ssga2.json"


def run_ssga2(targets: np.ndarray, seed: int, budget: int, deadline_s: float = np.inf) -> np.ndarray:
    """SSGA-2 with its defaults (population 200)."""
    return plan(targets, ARM, seed=seed, evaluations=budget).trajectory_rad


def run_cma(targets: np.ndarray, seed: int, budget: int, deadline_s: float = np.inf, sigma0: float = 0.1) -> np.ndarray:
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
    while used < budget and _clock() < deadline_s:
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


def run_random(targets: np.ndarray, seed: int, budget: int, deadline_s: float = np.inf) -> np.ndarray:
    """Uniform random trajectories within the joint limits; keep the best."""
    fitness = TrajectoryFitness(targets, ARM, Ssga2Config().eta)
    rng = np.random.default_rng(seed)
    lo, hi = arm_limits(ARM)
    best, best_f, used = None, np.inf, 0
    while used < budget and (best is None or _clock() < deadline_s):
        b = min(1000, budget - used)
        cands = rng.uniform(lo, hi, size=(b, len(targets), 4))
        f = fitness(cands)
        used += b
        i = int(np.argmin(f))
        if f[i] < best_f:
            best, best_f = cands[i], float(f[i])
    return best


class _Spent(Exception):
    """The evaluation budget or the deadline of a least-squares run is used up."""


def _least_squares(targets: np.ndarray, budget: int, deadline_s: float, eq7: bool) -> np.ndarray:
    """scipy ``least_squares`` (trust-region reflective, 2-point finite differences, joint-limit bounds).

    Residuals: the end-effector errors (3m, metres; plain inverse kinematics, f_d left out) or,
    with ``eq7``, sqrt(distance) per configuration and sqrt(eta) x joint steps, whose squares sum
    to eq. (7) exactly. The best trajectory by eq. (7) among all calls is returned.
    """
    from scipy.optimize import least_squares

    eta = Ssga2Config().eta
    fitness = TrajectoryFitness(targets, ARM, eta)
    m = len(targets)
    lo, hi = arm_limits(ARM)
    state = {"used": 0, "best_f": np.inf, "best": None}

    def residuals(v: np.ndarray) -> np.ndarray:
        if state["used"] >= budget or (state["best"] is not None and _clock() >= deadline_s):
            raise _Spent
        state["used"] += 1
        q = v.reshape(m, 4)
        f = float(fitness(q[None])[0])
        if f < state["best_f"]:
            state["best_f"], state["best"] = f, q.copy()
        err = kinematics.forward(ARM, q) - targets
        if not eq7:
            return err.ravel()
        return np.concatenate([np.sqrt(np.linalg.norm(err, axis=1) + 1e-15), np.sqrt(eta) * np.diff(q, axis=0).ravel()])

    x0 = np.clip(neutral_trajectory(ARM, m), lo + 1e-6, hi - 1e-6).ravel()
    try:
        least_squares(residuals, x0, bounds=(np.tile(lo, m), np.tile(hi, m)), method="trf", jac="2-point",
                      max_nfev=10**7, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    except _Spent:
        pass
    return state["best"]


def run_lsq(targets: np.ndarray, seed: int, budget: int, deadline_s: float = np.inf) -> np.ndarray:
    """Least squares on the end-effector errors alone (inverse kinematics)."""
    return _least_squares(targets, budget, deadline_s, eq7=False)


def run_lsq_eq7(targets: np.ndarray, seed: int, budget: int, deadline_s: float = np.inf) -> np.ndarray:
    """Least squares on residuals whose squares sum to eq. (7)."""
    return _least_squares(targets, budget, deadline_s, eq7=True)


METHODS = {"ssga2": run_ssga2, "cma-es": run_cma, "lsq": run_lsq, "lsq-eq7": run_lsq_eq7, "random": run_random}
#: The rivals that also run with SSGA-2's time instead of its evaluation budget.
TIMED = ("cma-es", "lsq", "lsq-eq7")


def _row(name: str, budget_label: str, problems: int, fits: list, errs: list, times: list) -> dict:
    return {"method": name, "budget": budget_label, "problems": problems,
            "fitness_median": float(np.median(fits)), "error_mm_median": float(np.median(errs)),
            "error_mm_mean": float(np.mean(errs)), "error_mm_max": float(np.max(errs)),
            "time_ms_median": 1000.0 * float(np.median(times)), "fitness": fits, "error_mm": errs}


def main(argv: list[str] | None = None) -> dict:
    """Run every method on every problem and budget, then the rivals at SSGA-2's time; print, write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5 problems, budgets 1000 and 5000")
    ap.add_argument("--problems", type=int, default=20)
    ap.add_argument("--budgets", type=int, nargs="+", default=[1000, 5000])
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    problems, budgets = (5, [1000, 5000]) if args.quick else (args.problems, args.budgets)
    cfg = Ssga2Config()
    m, eta = cfg.intermediate_points, cfg.eta
    paths = [reachable_path(ARM, m, np.random.default_rng(1000 + i))[1] for i in range(problems)]
    plan(paths[0], ARM, seed=0)  # warm caches (URDF parse) outside the timings
    rows = []
    ssga2_times = [np.nan] * problems
    for budget in budgets:
        for name in args.methods:
            fits, errs, times = [], [], []
            for i, targets in enumerate(paths):
                t0 = _clock()
                traj = METHODS[name](targets, i, budget)
                times.append(_clock() - t0)
                if name == "ssga2" and budget == cfg.evaluations:
                    ssga2_times[i] = times[-1]
                fitness = TrajectoryFitness(targets, ARM, eta)
                fits.append(float(fitness(traj[None])[0]))
                errs.append(float(np.mean(fitness.errors_m(traj))) * 1000.0)
            rows.append(_row(name, str(budget), problems, fits, errs, times))
            print(f"  done {name} @ {budget}", file=sys.stderr, flush=True)
    if not np.isnan(ssga2_times).any():
        for name in [n for n in TIMED if n in args.methods]:
            fits, errs, times = [], [], []
            for i, targets in enumerate(paths):
                t0 = _clock()
                traj = METHODS[name](targets, i, 10**9, deadline_s=t0 + ssga2_times[i])
                times.append(_clock() - t0)
                fitness = TrajectoryFitness(targets, ARM, eta)
                fits.append(float(fitness(traj[None])[0]))
                errs.append(float(np.mean(fitness.errors_m(traj))) * 1000.0)
            rows.append(_row(name, "ssga2 time", problems, fits, errs, times))
            print(f"  done {name} @ ssga2 time", file=sys.stderr, flush=True)
    print(f"SSGA-2 benchmark: {problems} reachable paths, m={m}, eta={eta}, arm={ARM}, from the neutral "
          "trajectory, medians over paths (err = mean end-effector distance of a path)")
    print(f"{'method':<8} {'budget':>10} {'fitness':>9} {'err mm med':>10} {'err mm mean':>11} {'err mm max':>10} "
          f"{'time ms':>8}")
    for r in rows:
        print(f"{r['method']:<8} {r['budget']:>10} {r['fitness_median']:>9.5f} {r['error_mm_median']:>10.4f} "
              f"{r['error_mm_mean']:>11.4f} {r['error_mm_max']:>10.4f} {r['time_ms_median']:>8.1f}")
    out = {"problems": problems, "m": m, "eta": eta, "arm": ARM, "python": platform.python_version(),
           "machine": platform.machine(), "rows": rows}
    write_json(args.out, out)
    return out


if __name__ == "__main__":
    main()
