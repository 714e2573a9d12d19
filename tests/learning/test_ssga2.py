"""SSGA-2: eq. (6)-(7) by hand, joint limits, reproducibility, convergence, and what the GA phase does."""
import numpy as np
import pytest

from common.config.learning import Ssga2Config
from common.joints import arm_limits
from motion_cpu.planning import kinematics, ssga2
from motion_cpu.planning.fitness import TrajectoryFitness
from motion_cpu.planning.targets import reachable_path
from motion_cpu.planning.ssga2 import PlanError, _initial_population, neutral_trajectory, plan


def test_eq7_fitness_by_hand():
    traj = np.array([[0.0, 0.0, 0.0, 0.3], [0.1, 0.0, 0.2, 0.3]])
    pos = kinematics.forward("right", traj)
    targets = pos + np.array([[0.0, 0.0, 0.01], [0.03, 0.04, 0.0]])  # 1 cm and 5 cm off
    fit = TrajectoryFitness(targets, "right", eta=0.5)
    f_p, f_d = fit.terms(traj)
    assert f_p == pytest.approx(0.06)
    assert f_d == pytest.approx(0.1 ** 2 + 0.2 ** 2)
    assert fit(traj[None])[0] == pytest.approx(0.06 + 0.5 * 0.05)
    # With a start configuration, the first step counts too.
    start = np.array([0.0, 0.0, 0.0, 0.0])
    assert TrajectoryFitness(targets, "right", 0.5, start).terms(traj)[1] == pytest.approx(0.05 + 0.3 ** 2)


def test_eq6_initial_population_is_init_plus_gaussian_noise():
    init = np.arange(8.0).reshape(2, 4)
    pop = _initial_population(init, 4000, 0.1, np.random.default_rng(0))
    assert np.array_equal(pop[0], init)
    noise = pop[1:] - init
    assert abs(noise.mean()) < 0.01 and noise.std() == pytest.approx(0.1, rel=0.05)


def test_plan_reaches_reachable_path_within_limits_and_is_reproducible():
    truth, targets = reachable_path("right", 10, np.random.default_rng(3))
    a = plan(targets, "right", seed=5)
    b = plan(targets, "right", seed=5)
    c = plan(targets, "right", seed=6)
    assert np.array_equal(a.trajectory_rad, b.trajectory_rad) and a.fitness == b.fitness
    assert not np.array_equal(a.trajectory_rad, c.trajectory_rad)
    lo, hi = arm_limits("right")
    assert np.all(a.trajectory_rad >= lo) and np.all(a.trajectory_rad <= hi)
    # Measured on the benchmark's paths: ~1e-8 mm median, worst < 1e-6 mm (docs/benchmarks.md).
    assert a.mean_error_m < 1e-6 and np.max(a.errors_m) < 1e-5
    assert Ssga2Config().ga_share * 5000 < a.evaluations <= 5000  # the local search ran after the GA phase
    # History: evaluations increase, best fitness never gets worse, and it ends at the result.
    h = a.history
    assert np.all(np.diff(h[:, 0]) > 0) and np.all(np.diff(h[:, 1]) <= 0) and h[-1, 0] == a.evaluations
    assert h[-1, 1] == pytest.approx(a.fitness, abs=1e-9)
    assert a.fitness == pytest.approx(a.f_p + 0.05 * a.f_d, abs=1e-9)
    assert a.fitness < h[0, 1]


def test_steady_state_loop_runs_at_a_small_budget():
    _, targets = reachable_path("right", 10, np.random.default_rng(3))
    res = plan(targets, "right", seed=1, evaluations=1000, config=Ssga2Config(ga_share=0.2))
    # The GA phase (200 evaluations at ga_share 0.2) is half initial population (eq. 6 and the uniform
    # pool), half steady-state loop.
    ga_rows = res.history[res.history[:, 0] <= 200]
    assert len(ga_rows) >= 3 and ga_rows[-1, 0] == 200
    assert res.ga_fitness < res.history[0, 1]


def _ga_phase(problem: int, evolve, evaluations: int = 3000) -> tuple[float, float, float]:
    """Initial population (200, eq. 6) then ``evolve`` up to ``evaluations``: best f before, after; worst's change."""
    cfg = Ssga2Config()
    _, targets = reachable_path("right", 10, np.random.default_rng(50 + problem))
    lo, hi = arm_limits("right")
    search = ssga2._Search(TrajectoryFitness(targets, "right", cfg.eta), lo, hi, evaluations)
    rng = np.random.default_rng(problem)
    pop = _initial_population(neutral_trajectory("right", 10), cfg.population, cfg.init_noise_rad, rng)
    fit = search.evaluate(pop)
    best0, worst0 = fit.min(), fit.max()
    evolve(search, pop, fit, evaluations, cfg, rng)
    assert search.used == evaluations
    assert np.allclose(fit, search.fitness(pop))  # the population and its fitness agree
    return best0, float(fit.min()), float(fit.max()) - worst0


def _sampling(draw):
    """A control GA phase: children drawn by ``draw(rng, n, shape, search)``, with the same selection."""
    def evolve(search, pop, fit, evaluations, cfg, rng):
        g = len(pop)
        while search.used < evaluations:
            children = draw(rng, min(cfg.batch, evaluations - search.used), pop.shape[1:], search)
            both = np.concatenate([fit, search.evaluate(children)])
            keep = np.argsort(both)[:g]
            pop[:], fit[:] = np.concatenate([pop, children])[keep], both[keep]
    return evolve


# Random sampling as eq. 6 draws the initial population, and uniformly within the joint limits.
_EQ6_DRAWS = _sampling(lambda rng, n, shape, search: neutral_trajectory("right", shape[0])[None]
                       + Ssga2Config().init_noise_rad * rng.standard_normal((n,) + shape))
_UNIFORM_DRAWS = _sampling(lambda rng, n, shape, search: rng.uniform(search.lo, search.hi, (n,) + shape))


@pytest.mark.parametrize("problem", range(6))
def test_evolution_beats_random_sampling_at_equal_evaluations(problem):
    # Measured at 3000 evaluations: the loop's best is 0.15-0.34 of eq.-6 sampling's, 0.18-0.59 of uniform's.
    best0, best_ga, worse_ga = _ga_phase(problem, ssga2.steady_state)
    _, best_eq6, _ = _ga_phase(problem, _EQ6_DRAWS)
    _, best_uniform, _ = _ga_phase(problem, _UNIFORM_DRAWS)
    assert best_ga < 0.75 * min(best_eq6, best_uniform)
    assert best_ga < 0.5 * best0       # the elite improved (the best is kept, children are bred from it)
    assert worse_ga <= 0.0             # selection removed the worst: the worst never got worse


def test_mutation_step_adapts_to_the_parents_fitness():
    # Identical individuals, so a child differs from them only by its mutation, of size step * N(0, 1).
    cfg = Ssga2Config()
    pop = np.zeros((200, 10, 4))

    def spread(fit):
        kids = ssga2._children(pop, fit, 2000, cfg, np.random.default_rng(1))
        return np.median(np.abs(kids[kids != 0.0])) / 0.6745  # the std of the mutation

    one_good = np.ones(200)
    one_good[0] = 0.0   # every other parent is as bad as the population gets: large steps
    one_bad = np.zeros(200)
    one_bad[0] = 1.0    # every other parent is as good as the best: small steps
    assert spread(one_good) == pytest.approx(cfg.mutation_max_rad, rel=0.1)
    assert spread(one_bad) == pytest.approx(cfg.mutation_min_rad, rel=0.1)


def test_children_inherit_from_the_elite():
    # Elite crossover: about half of each child's configurations are the elite's, unchanged but one.
    cfg = Ssga2Config()
    rng = np.random.default_rng(0)
    pop = rng.uniform(-1, 1, (200, 10, 4))
    fit = rng.uniform(1, 2, 200)
    fit[17] = 0.5
    kids = ssga2._children(pop, fit, 400, cfg, rng)
    from_elite = np.all(kids == pop[17][None], axis=2).mean()
    assert 0.4 < from_elite < 0.5  # 1/2 per configuration, less the one mutated configuration
    # Mutation changes exactly one configuration of each child (it is found in no individual).
    same = np.all(kids[:, :, None, :] == np.swapaxes(pop, 0, 1)[None], axis=3).any(axis=2)  # (400, 10)
    assert np.all((~same).sum(axis=1) == 1)


def test_plan_starts_from_knowledge_base_trajectory():
    # A warm start (eq. 6 around a stored trajectory) reaches exactly even when the budget is tiny.
    truth, targets = reachable_path("left", 10, np.random.default_rng(4))
    warm = plan(targets, "left", initial=truth + 0.02, evaluations=300, population=100, seed=0)
    cold = plan(targets, "left", evaluations=300, population=100, seed=0)
    assert warm.ga_fitness < 0.5 * cold.ga_fitness
    assert warm.mean_error_m < 1e-6


def test_targets_out_of_reach_clip_to_limits():
    targets = np.tile([2.0, 0.0, 3.0], (5, 1))  # far away
    res = plan(targets, "right", evaluations=400, population=50)
    lo, hi = arm_limits("right")
    assert np.all(res.trajectory_rad >= lo) and np.all(res.trajectory_rad <= hi)


def test_plan_rejects_bad_arguments():
    targets = np.zeros((10, 3))
    with pytest.raises(PlanError):
        plan(np.zeros((10, 2)), "right")
    with pytest.raises(PlanError):
        plan(targets, "right", initial=np.zeros((9, 4)))
    with pytest.raises(PlanError):
        plan(targets, "up")
    with pytest.raises(PlanError):
        plan(targets, "right", evaluations=10, population=200)
    assert neutral_trajectory("right", 3).shape == (3, 4)


def test_more_local_rounds_never_return_a_worse_plan():
    _, targets = reachable_path("right", 10, np.random.default_rng(7))
    one = plan(targets, "right", seed=2, config=Ssga2Config(local_rounds=1))
    three = plan(targets, "right", seed=2, config=Ssga2Config(local_rounds=3))
    assert three.evaluations > one.evaluations  # the later rounds ran
    assert three.fitness <= one.fitness + 1e-12


def test_banded_step_is_the_dense_gauss_newton_step():
    """The step (a banded Cholesky solve) equals a dense (4m x 4m) solve built by hand, with joints
    held at limits, for a few configurations and for a gesture's many."""
    from motion_cpu.planning.local_search import GaussNewton, _difference_hessian

    lo, hi = arm_limits("right")
    rng = np.random.default_rng(4)
    for m, start in [(3, np.zeros(4)), (7, None), (7, np.zeros(4)), (33, None), (33, np.zeros(4))]:
        _, targets = reachable_path("right", m, rng)
        fit = TrajectoryFitness(targets, "right", 0.05, start)
        x = rng.uniform(lo, hi, size=(3, m, 4))
        x[0, 2, 0], x[1, :, 3] = lo[0], hi[3]  # at a limit: held if the step would push past it
        gn = GaussNewton(fit, lo, hi, 3)
        gn.lam = np.array([1e-4, 1e-2, 1.0])
        got = gn.step(x)
        # The same step by a dense solve, built as the docstring of local_search.py says.
        pos, jac = kinematics.jacobian("right", x)
        err = pos - targets
        w = 1.0 / np.linalg.norm(err, axis=-1)
        for b in range(3):
            h = 2 * 0.05 * np.kron(_difference_hessian(m, start is not None), np.eye(4))
            for i in range(m):
                h[4 * i:4 * i + 4, 4 * i:4 * i + 4] += w[b, i] * jac[b, i].T @ jac[b, i]
            h[np.diag_indices(4 * m)] += gn.lam[b] * (1 + np.diag(h))
            g = np.concatenate([w[b, i] * jac[b, i].T @ err[b, i] for i in range(m)])
            g += gn.gradient_motion(x[b:b + 1])[0].ravel()
            xf = x[b].ravel()
            held = ((xf <= np.tile(lo, m) + 1e-12) & (g > 0)) | ((xf >= np.tile(hi, m) - 1e-12) & (g < 0))
            h[held, :] = 0.0
            h[:, held] = 0.0
            h[held, held] = 1.0
            g[held] = 0.0
            want = np.clip(xf + np.linalg.solve(h, -g), np.tile(lo, m), np.tile(hi, m)).reshape(m, 4)
            assert np.allclose(got[b], want, atol=1e-10)


def test_uniform_pool_finds_the_branch_far_from_the_neutral_pose():
    """Paths around yaw +-1.2 rad, elbow bent (bench_ablation_ga's elbow-flip family): from eq. 6
    around the neutral pose alone the plan stays in the wrong branch, far off its targets; with the
    pool of uniform starts it reaches them."""
    import sys
    from dataclasses import replace
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    from bench.bench_ablation_ga import problems

    probs = problems("elbow-flip", 6)[4:6]  # problems 4 and 5 of the bench's family
    for i, (targets, _) in enumerate(probs):
        with_pool = plan(targets, "right", seed=4 + i)
        without = plan(targets, "right", seed=4 + i, config=replace(Ssga2Config(), init_uniform_share=0.0))
        assert with_pool.mean_error_m < 1e-4
        assert without.mean_error_m > 0.01 and without.fitness > 10 * with_pool.fitness


def test_rounds_are_bounded_on_a_path_partly_out_of_reach():
    """No configuration can reach its target, so the rounds stop at max_local_rounds, not at the budget."""
    _, t = reachable_path("right", 10, np.random.default_rng(7003))
    targets = t.mean(axis=0) + 2.0 * (t - t.mean(axis=0)) + np.array([0.08, 0.0, 0.0])
    bounded = plan(targets, "right", seed=0)
    unbounded = plan(targets, "right", seed=0, config=Ssga2Config(max_local_rounds=1000))
    assert np.max(bounded.errors_m) > 0.01  # out of reach indeed
    assert bounded.evaluations < 0.6 * unbounded.evaluations
    assert bounded.fitness <= 1.05 * unbounded.fitness


def test_max_local_rounds_below_local_rounds_is_refused():
    from common.errors import ConfigError

    with pytest.raises(ConfigError, match="max_local_rounds"):
        Ssga2Config(local_rounds=3, max_local_rounds=2)


def test_a_warm_start_gets_its_own_shorter_ga_phase(monkeypatch):
    from motion_cpu.planning import ssga2
    seen = []
    real = ssga2.search_trajectory
    monkeypatch.setattr(ssga2, "search_trajectory", lambda f, init, rng, n, pop, cfg, **kw: seen.append(cfg.ga_share)
                        or real(f, init, rng, n, pop, cfg, **kw))
    truth, targets = reachable_path("right", 10, np.random.default_rng(5))
    cfg = Ssga2Config(ga_share=0.2, warm_ga_share=0.05)
    warm = plan(targets, "right", initial=truth + 0.1, seed=2, evaluations=2000, config=cfg)
    cold = plan(targets, "right", seed=2, evaluations=2000, config=cfg)
    assert seen == [0.05, 0.2]
    assert warm.fitness < cold.fitness  # and from near the answer the short phase is enough
