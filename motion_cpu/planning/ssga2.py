"""SSGA-2: the steady-state GA that plans an arm trajectory of m configurations, eq. (5)-(7), Fig. 6.

``plan(targets, arm)`` returns the best trajectory (m, 4) in rad, its fitness terms and the
best-fitness history (the paper's Fig. 11). Structure as in the paper: an initial population
around the knowledge base's trajectory (eq. 6); a steady-state loop that removes the worst
and inserts children of the elite (elite crossover) mutated with a step that adapts to the
parent's fitness; then local search, here damped Gauss-Newton steps with the FK's analytic
Jacobian from the best few individuals at once (a memetic GA; docs/learning.md). An addition:
part of the initial draws is uniform within the joint limits and kept aside as a pool of
local-search starts, which reaches solutions far from theta^INIT (``bench_ablation_ga.py``).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from common.config.learning import Ssga2Config
from common.joints import ARM_JOINTS, NEUTRAL_POSE_RAD, arm_limits
from motion_cpu.planning.fitness import PlanError, TrajectoryFitness
from motion_cpu.planning.local_search import JACOBIAN_COST_EVALS, GaussNewton, restore

#: The local search goes on from further starts while some configuration is farther than this from its target (m).
REACHED_M = 1e-6
#: At most this many reach-restoring steps end a local search. Each is kept while f_p falls by 0.1 %;
#: on a path held against a joint limit, where every clipped step gains a little, they ran on until
#: the budget was spent (~2,000 evaluations, ~70 ms of a 170 ms plan).
RESTORE_STEPS = 8

__all__ = ["PlanResult", "PlanError", "plan", "neutral_trajectory", "resample_trajectory"]


@dataclass(frozen=True)
class PlanResult:
    """The best trajectory found and how the search went."""

    trajectory_rad: np.ndarray   # (m, 4)
    fitness: float               # f of eq. (7)
    f_p: float                   # sum of end-effector distances to the targets (m)
    f_d: float                   # sum of squared joint steps (rad^2)
    errors_m: np.ndarray         # (m,) end-effector distance to each target (m)
    history: np.ndarray          # (k, 2): evaluations used, best fitness so far
    evaluations: int
    ga_fitness: float = float("nan")  # best fitness when the steady-state loop handed over
    #: (m,) seconds from the gesture's start at which configuration i is to be reached, or None.
    times_s: np.ndarray | None = None
    #: What the plan gave up to fit the arm's limits (``motion_cpu.planning.fit.Fit``), when it was fitted.
    fit: object | None = None
    #: Wall time (s) of each SSGA-2 run a trial made to reach this plan (``learner.plan_trial``: fitting
    #: to the limits and moving within reach plan again); empty for a single plan.
    ssga2_s: tuple[float, ...] = ()

    @property
    def mean_error_m(self) -> float:
        """Mean end-effector distance to the targets (m)."""
        return float(np.mean(self.errors_m))


def neutral_trajectory(arm: str, m: int) -> np.ndarray:
    """m copies of the arm's neutral pose (m, 4): where a fresh SOM node starts."""
    return np.tile([NEUTRAL_POSE_RAD[n] for n in ARM_JOINTS[arm]], (m, 1)).astype(float)


class _Search:
    """Evaluation bookkeeping shared by the GA phase and the local search."""

    def __init__(self, fitness: TrajectoryFitness, lo: np.ndarray, hi: np.ndarray, budget: int):
        self.fitness, self.lo, self.hi, self.budget = fitness, lo, hi, budget
        self.used = 0
        self.best_f = np.inf
        self.history: list[tuple[int, float]] = []

    def left(self) -> int:
        return self.budget - self.used

    def evaluate(self, thetas: np.ndarray) -> np.ndarray:
        """Clip to the joint limits in place, evaluate and count."""
        np.clip(thetas, self.lo, self.hi, out=thetas)
        f = self.fitness(thetas)
        self.used += len(thetas)
        return f

    def note(self, best_f: float) -> None:
        """Log the best fitness known after the evaluations used so far (Fig. 11)."""
        self.best_f = min(self.best_f, float(best_f))
        self.history.append((self.used, self.best_f))


def _initial_population(init: np.ndarray, size: int, beta_rad: float, rng: np.random.Generator) -> np.ndarray:
    """Eq. (6): theta_ijk = theta_jk^INIT + beta_j^I N(0, 1); the first individual is theta^INIT itself."""
    pop = init[None] + beta_rad * rng.standard_normal((size,) + init.shape)
    pop[0] = init
    return pop


def _children(pop: np.ndarray, fit: np.ndarray, b: int, cfg: Ssga2Config, rng: np.random.Generator) -> np.ndarray:
    """b children: elite crossover, then a fitness-adaptive mutation of one configuration each."""
    g, m = pop.shape[0], pop.shape[1]
    elite = int(np.argmin(fit))
    parents = rng.integers(g, size=b)
    # Elite crossover: each configuration comes from the elite with probability 1/2.
    take = rng.random((b, m, 1)) < 0.5
    children = np.where(take, pop[elite][None], pop[parents])
    # Adaptive mutation: a poor parent (relative to the population) mutates with a large step.
    f_lo, f_hi = fit.min(), fit.max()
    rel = (fit[parents] - f_lo) / (f_hi - f_lo + 1e-12)
    step = cfg.mutation_min_rad + (cfg.mutation_max_rad - cfg.mutation_min_rad) * rel
    k = rng.integers(m, size=b)
    children[np.arange(b), k] += step[:, None] * rng.standard_normal((b, 4))
    return children


def steady_state(search: _Search, pop: np.ndarray, fit: np.ndarray, evaluations: int, cfg: Ssga2Config,
                 rng: np.random.Generator) -> None:
    """The SSGA loop until ``evaluations`` are used: each child replaces the worst individual if better.

    Children come in batches of ``cfg.batch``; inserting a batch one child at a time, each
    removing the then-worst of the population plus itself, keeps the best g of the union.
    """
    g = pop.shape[0]
    while search.used < evaluations:
        b = min(cfg.batch, evaluations - search.used)
        children = _children(pop, fit, b, cfg, rng)
        f_children = search.evaluate(children)
        both = np.concatenate([fit, f_children])
        keep = np.argpartition(both, g - 1)[:g]  # selection removes the worst
        pop[:] = np.concatenate([pop, children])[keep]
        fit[:] = both[keep]
        search.note(fit.min())


def _distinct_best(pop: np.ndarray, fit: np.ndarray, k: int, tried: set[int], min_gap_rad: float = 0.05) -> np.ndarray:
    """Indices of up to k best individuals not yet ``tried``, skipping near-copies of one already taken."""
    taken: list[int] = []
    for i in np.argsort(fit):
        if int(i) in tried:
            continue
        if all(np.max(np.abs(pop[i] - pop[j])) > min_gap_rad for j in taken):
            taken.append(int(i))
            if len(taken) == k:
                break
    return np.array(taken)


def local_search(search: _Search, starts: np.ndarray, f_starts: np.ndarray, max_iterations: int,
                 stall_rel: float = 1e-9) -> tuple[np.ndarray, float]:
    """Damped Gauss-Newton from each start (k, m, 4) in one batch, then reach-restoring steps.

    Each iteration costs k (Jacobian + one evaluation); it ends after ``max_iterations``, when
    the budget is spent or no start has improved by more than ``stall_rel`` (relative) three
    times running. The last steps close the remaining distance to the targets with f_d left
    aside, kept while f_p falls (docs/learning.md).
    """
    fitness = search.fitness
    x, fx = starts.copy(), f_starts.copy()
    k = len(x)
    gn = GaussNewton(fitness, search.lo, search.hi, k)
    cost = k * (JACOBIAN_COST_EVALS + 1)
    polish_cost = 2 * (JACOBIAN_COST_EVALS + 1)
    stalled, it = 0, 0
    while search.left() >= cost + polish_cost and stalled < 3 and it < max_iterations:
        it += 1
        cand = gn.step(x)
        search.used += k * JACOBIAN_COST_EVALS
        fc = search.evaluate(cand)
        ok = fc < fx
        gain = np.max(np.where(ok, (fx - fc) / np.maximum(fx, 1e-300), 0.0))
        gn.accepted(ok)
        x[ok], fx[ok] = cand[ok], fc[ok]
        stalled = stalled + 1 if gain < stall_rel else 0
        search.note(fx.min())
    best = int(np.argmin(fx))
    xb, fb = x[best], float(fx[best])
    f_p, _ = fitness.terms(xb)
    for _ in range(RESTORE_STEPS):
        if search.left() < JACOBIAN_COST_EVALS + 1:
            break
        cand = restore(fitness.arm, xb, fitness.targets_m, search.lo, search.hi)
        search.used += JACOBIAN_COST_EVALS
        fc = float(search.evaluate(cand[None])[0])
        fp_c, _ = fitness.terms(cand)
        better = fp_c < 0.999 * f_p
        if better:
            xb, fb, f_p = cand, fc, fp_c
        search.history.append((search.used, fb))
        if not better:
            break
    return xb, fb


def plan(targets, arm: str, *, initial=None, seed: int = 0, evaluations: int = 5000, population: int = 200,
         start=None, config: Ssga2Config | None = None, times_s=None) -> PlanResult:
    """Plan a trajectory whose end effector passes through ``targets`` (m, 3) in metres.

    ``initial`` (m, 4) in rad is the knowledge base's trajectory for the selected node (None:
    the neutral pose); ``start`` (4,) the current configuration, if f_d should include it;
    ``times_s`` (m,) when each target is to be reached (from the gesture's start), carried
    into the result for the player.
    """
    cfg = config or Ssga2Config()
    if arm not in ARM_JOINTS:
        raise PlanError(f"arm must be 'right' or 'left', got {arm!r}")
    fitness = TrajectoryFitness(targets, arm, cfg.eta, start)
    m = fitness.m
    init = neutral_trajectory(arm, m) if initial is None else np.array(initial, dtype=float)
    if init.shape != (m, 4) or not np.all(np.isfinite(init)):
        raise PlanError(f"initial must be a finite array ({m}, 4) in rad, got shape {init.shape}")
    if not isinstance(population, int) or population < 2:
        raise PlanError(f"population must be an integer >= 2, got {population!r}")
    if not isinstance(evaluations, int) or evaluations < population:
        raise PlanError(f"evaluations must be an integer >= population ({population}), got {evaluations!r}")
    if times_s is not None:
        times_s = np.array(times_s, dtype=float)
        if times_s.shape != (m,) or not np.all(np.isfinite(times_s)) or times_s[0] != 0.0 \
                or np.any(np.diff(times_s) <= 0):
            raise PlanError(f"times_s must be {m} strictly increasing finite seconds starting at 0.0")
    if initial is not None:  # a warm start (eq. 6): a shorter GA phase, the local search finishes it
        cfg = replace(cfg, ga_share=cfg.warm_ga_share)
    res = search_trajectory(fitness, init, np.random.default_rng(seed), evaluations, population, cfg)
    return res if times_s is None else replace(res, times_s=times_s)


def resample_trajectory(trajectory_rad: np.ndarray, times_s: np.ndarray | None, new_times_s: np.ndarray) -> np.ndarray:
    """A stored trajectory (k, 4) read at other times (m,): both time bases scaled to [0, 1].

    How a node's best trajectory becomes theta^INIT (eq. 6) for a gesture whose m differs.
    Untimed trajectories count as evenly spread.
    """
    traj = np.asarray(trajectory_rad, dtype=float)
    old = np.linspace(0.0, 1.0, len(traj)) if times_s is None else np.asarray(times_s, dtype=float)
    old = (old - old[0]) / max(old[-1] - old[0], 1e-12)
    new = np.asarray(new_times_s, dtype=float)
    new = (new - new[0]) / max(new[-1] - new[0], 1e-12)
    return np.stack([np.interp(new, old, traj[:, j]) for j in range(traj.shape[1])], axis=-1)


def search_trajectory(fitness: TrajectoryFitness, init: np.ndarray, rng: np.random.Generator, evaluations: int,
                      population: int, cfg: Ssga2Config, evolve=steady_state) -> PlanResult:
    """The search behind :func:`plan`; ``evolve`` is the GA phase (the ablation benchmark swaps it)."""
    lo, hi = arm_limits(fitness.arm)
    search = _Search(fitness, lo, hi, evaluations)
    # The GA phase gets ga_share of the budget; at least half of it goes to the steady-state loop.
    ga_end = max(2, int(round(cfg.ga_share * evaluations)))
    g = max(2, min(population, ga_end // 2))
    # A share of the initial draws is uniform within the limits and kept out of the evolution: a
    # pool of starts in the other elbow and yaw branches, which eq. 6 around one pose never reaches
    # and the elite crossover would breed out (bench/bench_ablation_ga.py, docs/learning.md).
    with_pool = cfg.local_starts > 1 and cfg.uniform_starts > 0
    n_pool = max(0, min(g - 2, int(round(cfg.init_uniform_share * g)))) if with_pool else 0
    pool = rng.uniform(lo, hi, size=(n_pool,) + init.shape)
    f_pool = search.evaluate(pool) if n_pool else np.zeros(0)
    pop = _initial_population(np.clip(init, lo, hi), g - n_pool, cfg.init_noise_rad, rng)
    fit = search.evaluate(pop)
    search.note(min(fit.min(), f_pool.min(initial=np.inf)))
    evolve(search, pop, fit, ga_end, cfg, rng)
    ga_fitness = float(fit.min())
    x, fx = pop[int(np.argmin(fit))].copy(), ga_fitness
    tried: set[int] = set()
    tried_pool: set[int] = set()
    rounds = 0
    # Local search from the best distinct individuals (``uniform_starts`` of them from the pool);
    # the next ones while the hand is off its targets (a poor basin) and the budget lasts.
    k_pool = min(cfg.uniform_starts, cfg.local_starts - 1) if n_pool else 0
    while search.left() >= cfg.local_starts * (JACOBIAN_COST_EVALS + 1) + 2 * (JACOBIAN_COST_EVALS + 1):
        chosen = _distinct_best(pop, fit, cfg.local_starts - k_pool, tried)
        chosen_pool = _distinct_best(pool, f_pool, k_pool, tried_pool) if k_pool else np.zeros(0, dtype=int)
        if len(chosen) + len(chosen_pool) == 0:
            break
        tried.update(int(i) for i in chosen)
        tried_pool.update(int(i) for i in chosen_pool)
        starts = np.concatenate([pop[chosen.astype(int)], pool[chosen_pool.astype(int)]])
        f_starts = np.concatenate([fit[chosen.astype(int)], f_pool[chosen_pool.astype(int)]])
        xl, fl = local_search(search, starts, f_starts, cfg.local_iterations)
        if fl < fx:
            x, fx = xl, fl
        rounds += 1
        if rounds >= cfg.max_local_rounds or (rounds >= cfg.local_rounds and np.max(fitness.errors_m(x)) < REACHED_M):
            break
    if search.history[-1][0] == search.used:
        search.history[-1] = (search.used, float(fx))  # the history ends at the result
    else:
        search.history.append((search.used, float(fx)))
    f_p, f_d = fitness.terms(x)
    return PlanResult(trajectory_rad=x, fitness=float(fx), f_p=float(f_p), f_d=float(f_d),
                      errors_m=fitness.errors_m(x), history=np.array(search.history), evaluations=search.used,
                      ga_fitness=ga_fitness)
