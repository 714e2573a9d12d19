"""SSGA-2: the steady-state GA that plans an arm trajectory of m configurations, eq. (5)-(7), Fig. 6.

``plan(targets, arm)`` returns the best trajectory (m, 4) in rad, its fitness terms and the
best-fitness history (the paper's Fig. 11). Structure as in the paper: an initial population
around the knowledge base's trajectory (eq. 6); a steady-state loop that removes the worst
and inserts a child of the elite (elite crossover) mutated with a step that adapts to the
parent's fitness; then local hill-climbing on the elite. The hill-climber perturbs one
configuration at a time and learns a step direction per configuration (docs/learning.md).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.config.learning import Ssga2Config
from common.joints import ARM_JOINTS, NEUTRAL_POSE_RAD, arm_limits
from motion_cpu.planning.fitness import PlanError, TrajectoryFitness

__all__ = ["PlanResult", "PlanError", "plan", "neutral_trajectory"]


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

    @property
    def mean_error_m(self) -> float:
        """Mean end-effector distance to the targets (m)."""
        return float(np.mean(self.errors_m))


def neutral_trajectory(arm: str, m: int) -> np.ndarray:
    """m copies of the arm's neutral pose (m, 4): where a fresh SOM node starts."""
    return np.tile([NEUTRAL_POSE_RAD[n] for n in ARM_JOINTS[arm]], (m, 1)).astype(float)


class _Search:
    """Evaluation bookkeeping shared by the GA phase and the hill-climber."""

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


def _steady_state(search: _Search, pop: np.ndarray, fit: np.ndarray, evaluations: int, cfg: Ssga2Config,
                  rng: np.random.Generator) -> None:
    """The SSGA loop: elite crossover + fitness-adaptive mutation; each child replaces the worst if better."""
    g, m = pop.shape[0], pop.shape[1]
    while search.used < evaluations:
        b = min(cfg.batch, evaluations - search.used)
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
        f_children = search.evaluate(children)
        for child, f_child in zip(children, f_children):
            worst = int(np.argmax(fit))  # selection removes the worst individual
            if f_child < fit[worst]:
                pop[worst], fit[worst] = child, f_child
        search.note(fit.min())


def _hill_climb(search: _Search, x: np.ndarray, fx: float, rng: np.random.Generator,
                tries: int = 4, step0_rad: float = 0.05, block_every: int = 3) -> tuple[np.ndarray, float]:
    """Local hill-climbing on one trajectory, mostly one configuration per candidate.

    Configurations of one parity are perturbed in the same batch; since a configuration
    meets only its neighbours in f_d, the accepted changes add up exactly. Each
    configuration keeps its own step size (grown on success, shrunk on failure) and a
    learned direction (a running mean of accepted steps) that follows the ridge its
    redundant joint leaves in the fitness landscape. Every ``block_every``-th batch moves
    runs of neighbouring configurations together, along their learned directions.
    """
    m = len(x)
    sigma = np.full(m, step0_rad)
    direction = np.zeros((m, 4))
    parity, rounds = 0, 0
    while True:
        rounds += 1
        block = block_every > 0 and rounds % block_every == 0
        ks = np.arange(m) if block else np.arange(parity, m, 2)
        if not block:
            parity ^= 1
        n = len(ks) * tries if not block else 2 * tries
        if search.left() < n:
            n = search.left()
            if n < 1:
                break
            ks = ks[: max(1, n // tries)] if not block else ks
        cands = np.repeat(x[None], n, axis=0)
        if block:
            # A run of neighbouring configurations steps together (a collective move along the ridges).
            start = rng.integers(m, size=n)
            length = rng.integers(2, m + 1, size=n)
            idx = np.arange(m)
            mask = (idx[None] >= start[:, None]) & (idx[None] < (start + length)[:, None])
            scale = rng.standard_normal(n)[:, None, None]
            noise = 0.3 * sigma[None, :, None] * rng.standard_normal((n, m, 4))
            cands += mask[:, :, None] * (scale * direction[None] * 2.0 + noise)
        else:
            n = len(ks) * tries if n >= len(ks) * tries else n
            ks = ks[: int(np.ceil(n / tries))]
            kk = np.repeat(ks, tries)[:n]
            steps = sigma[kk, None] * rng.standard_normal((n, 4))
            first = np.arange(0, n, tries)
            steps[first] = 1.5 * direction[kk[first]] + 0.3 * steps[first]
            cands[np.arange(n), kk] += steps
        f = search.evaluate(cands)
        if block:
            i = int(np.argmin(f))
            if f[i] < fx:
                delta = cands[i] - x
                moved = np.any(delta != 0.0, axis=1)
                direction[moved] = 0.6 * direction[moved] + 0.4 * delta[moved]
                x, fx = cands[i].copy(), float(f[i])
            search.note(fx)
            continue
        f_before = fx
        for k in ks:
            rows = np.flatnonzero(kk == k)
            j = rows[np.argmin(f[rows])]
            if f[j] < f_before:
                delta = cands[j, k] - x[k]
                x[k] = cands[j, k]
                fx += f[j] - f_before  # independent changes (same parity) add up exactly
                direction[k] = 0.6 * direction[k] + 0.4 * delta
                sigma[k] *= 1.5
            else:
                direction[k] *= 0.5
                sigma[k] *= 0.75
        np.clip(sigma, 1e-6, 0.5, out=sigma)
        search.note(fx)
    return x, float(fx)


def plan(targets, arm: str, *, initial=None, seed: int = 0, evaluations: int = 5000, population: int = 200,
         start=None, config: Ssga2Config | None = None) -> PlanResult:
    """Plan a trajectory whose end effector passes through ``targets`` (m, 3) in metres.

    ``initial`` (m, 4) in rad is the knowledge base's trajectory for the selected node (None:
    the neutral pose); ``start`` (4,) the current configuration, if f_d should include it.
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
    rng = np.random.default_rng(seed)
    lo, hi = arm_limits(arm)
    search = _Search(fitness, lo, hi, evaluations)
    pop = _initial_population(np.clip(init, lo, hi), population, cfg.init_noise_rad, rng)
    fit = search.evaluate(pop)
    search.note(fit.min())
    ga_end = max(search.used, int(round(cfg.ga_share * evaluations)))
    _steady_state(search, pop, fit, ga_end, cfg, rng)
    elite = int(np.argmin(fit))
    x, fx = _hill_climb(search, pop[elite].copy(), float(fit[elite]), rng)
    f_p, f_d = fitness.terms(x)
    return PlanResult(trajectory_rad=x, fitness=float(fx), f_p=float(f_p), f_d=float(f_d),
                      errors_m=fitness.errors_m(x), history=np.array(search.history), evaluations=search.used)
