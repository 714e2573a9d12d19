"""Ablation of SSGA-2: what the evolution and the local optimiser each buy, at equal evaluations.

Run ``python -m bench.bench_ablation_ssga2`` (or ``--quick``). Prints a table and writes
``bench/results/ablation_ssga2.json``. Every variant starts from the neutral trajectory on
the same seeded reachable paths and gets the same evaluation budget of eq. (7):

- ``ssga2``: the planner as shipped (eq. 6 population, steady-state loop, local search);
- ``random+local``: the steady-state loop replaced by random sampling (children drawn as
  eq. 6 draws the population, same selection), then the same local search;
- ``uniform+local``: children drawn uniformly within the joint limits, then the local search;
- ``local only``: no population at all, the local search from the initial trajectory;
- ``ga only``: the whole budget to the GA (eq. 6 + steady-state loop), no local search.

Each runs with the default number of local-search starts and with a single start (``/1``),
where the start the GA phase hands over matters most.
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

from common.config.learning import Ssga2Config  # noqa: E402
from common.joints import arm_limits  # noqa: E402
from motion_cpu.planning import ssga2  # noqa: E402
from motion_cpu.planning.fitness import TrajectoryFitness  # noqa: E402
from motion_cpu.planning.targets import reachable_path  # noqa: E402
from bench.report import write_json  # noqa: E402

ARM = "right"
RESULTS = ROOT / "bench" / "results" / "ablation_ssga2.json"
# Times are this process's CPU time (time.process_time), robust to the load of a shared machine.


def random_sampling(search, pop, fit, evaluations, cfg, rng) -> None:
    """The GA phase without evolution: children are eq. 6 draws around the initial trajectory."""
    init = pop[0].copy()
    g = len(pop)
    while search.used < evaluations:
        b = min(cfg.batch, evaluations - search.used)
        children = init[None] + cfg.init_noise_rad * rng.standard_normal((b,) + init.shape)
        f_children = search.evaluate(children)
        both = np.concatenate([fit, f_children])
        keep = np.argpartition(both, g - 1)[:g]
        pop[:] = np.concatenate([pop, children])[keep]
        fit[:] = both[keep]
        search.note(fit.min())


def uniform_sampling(search, pop, fit, evaluations, cfg, rng) -> None:
    """The GA phase without evolution: children uniform within the joint limits."""
    g = len(pop)
    while search.used < evaluations:
        b = min(cfg.batch, evaluations - search.used)
        children = rng.uniform(search.lo, search.hi, size=(b,) + pop.shape[1:])
        f_children = search.evaluate(children)
        both = np.concatenate([fit, f_children])
        keep = np.argpartition(both, g - 1)[:g]
        pop[:] = np.concatenate([pop, children])[keep]
        fit[:] = both[keep]
        search.note(fit.min())


def run(variant: str, targets: np.ndarray, seed: int, budget: int, starts: int) -> ssga2.PlanResult:
    """One variant on one path, the local search from ``starts`` individuals."""
    cfg = replace(Ssga2Config(), local_starts=starts)
    fitness = TrajectoryFitness(targets, ARM, cfg.eta)
    init = ssga2.neutral_trajectory(ARM, len(targets))
    rng = np.random.default_rng(seed)
    if variant == "ssga2":
        return ssga2.plan(targets, ARM, seed=seed, evaluations=budget, config=cfg)
    if variant == "random+local":
        return ssga2.search_trajectory(fitness, init, rng, budget, cfg.population, cfg, evolve=random_sampling)
    if variant == "uniform+local":
        return ssga2.search_trajectory(fitness, init, rng, budget, cfg.population, cfg, evolve=uniform_sampling)
    if variant == "ga only":
        return ssga2.search_trajectory(fitness, init, rng, budget, cfg.population, replace(cfg, ga_share=1.0))
    if variant == "local only":
        lo, hi = arm_limits(ARM)
        search = ssga2._Search(fitness, lo, hi, budget)
        f0 = search.evaluate(init[None].copy())
        x, fx = ssga2.local_search(search, init[None].copy(), f0, max_iterations=budget)
        return ssga2.PlanResult(x, fx, *map(float, fitness.terms(x)), fitness.errors_m(x), np.array(search.history),
                                search.used)
    raise ValueError(variant)


VARIANTS = ("ssga2", "random+local", "uniform+local", "local only", "ga only")


def main(argv: list[str] | None = None) -> dict:
    """Run every variant on every path and budget; print the table, write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5 paths, budget 5000")
    ap.add_argument("--problems", type=int, default=20)
    ap.add_argument("--budgets", type=int, nargs="+", default=[1000, 5000])
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    problems, budgets = (5, [5000]) if args.quick else (args.problems, args.budgets)
    m = Ssga2Config().intermediate_points
    paths = [reachable_path(ARM, m, np.random.default_rng(1000 + i))[1] for i in range(problems)]
    rows = []
    default_starts = Ssga2Config().local_starts
    conditions = [(b, v, k) for b in budgets for k in (default_starts, 1) for v in VARIANTS
                  if not (k == 1 and v in ("local only", "ga only"))]
    for budget, variant, starts in conditions:
        fits, ga_fits, errs, times, used = [], [], [], [], []
        for i, targets in enumerate(paths):
            t0 = time.process_time()
            res = run(variant, targets, i, budget, starts)
            times.append(time.process_time() - t0)
            fits.append(res.fitness)
            ga_fits.append(res.ga_fitness)
            errs.append(res.mean_error_m * 1000.0)
            used.append(res.evaluations)
        label = variant if starts == default_starts or variant in ("local only", "ga only") else f"{variant}/1"
        rows.append({"variant": label, "local_starts": starts, "evaluations": budget,
                     "fitness_median": float(np.median(fits)),
                     "fitness_worst": float(np.max(fits)), "ga_fitness_median": float(np.median(ga_fits)),
                     "error_mm_median": float(np.median(errs)), "error_mm_max": float(np.max(errs)),
                     "evaluations_used_median": float(np.median(used)),
                     "time_ms_median": 1000.0 * float(np.median(times)), "fitness": fits, "error_mm": errs})
    print(f"SSGA-2 ablation: {problems} reachable paths, m={m}, arm={ARM}, from the neutral trajectory, "
          "medians over paths")
    print(f"{'variant':<16} {'budget':>6} {'used':>6} {'GA-phase f':>10} {'f med':>8} {'f worst':>8} "
          f"{'err mm med':>10} {'err mm max':>10} {'ms':>6}")
    for r in rows:
        print(f"{r['variant']:<16} {r['evaluations']:>6} {r['evaluations_used_median']:>6.0f} "
              f"{r['ga_fitness_median']:>10.4f} {r['fitness_median']:>8.5f} {r['fitness_worst']:>8.5f} "
              f"{r['error_mm_median']:>10.5f} {r['error_mm_max']:>10.5f} {r['time_ms_median']:>6.1f}")
    out = {"problems": problems, "m": m, "arm": ARM, "python": platform.python_version(), "rows": rows}
    write_json(args.out, out)
    return out


if __name__ == "__main__":
    main()
