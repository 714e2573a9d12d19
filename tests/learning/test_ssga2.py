"""SSGA-2: eq. (6)-(7) by hand, joint limits, reproducibility, convergence on reachable paths."""
import numpy as np
import pytest

from common.joints import arm_limits
from motion_cpu.planning import kinematics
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
    assert a.mean_error_m < 5e-3
    assert a.evaluations == 5000
    # History: evaluations increase, best fitness never gets worse, and it ends at the result.
    h = a.history
    assert np.all(np.diff(h[:, 0]) > 0) and np.all(np.diff(h[:, 1]) <= 0) and h[-1, 0] == 5000
    assert h[-1, 1] == pytest.approx(a.fitness, abs=1e-9)
    assert a.fitness == pytest.approx(a.f_p + 0.05 * a.f_d, abs=1e-9)
    assert a.fitness < h[0, 1]


def test_plan_starts_from_knowledge_base_trajectory():
    truth, targets = reachable_path("left", 10, np.random.default_rng(4))
    warm = plan(targets, "left", initial=truth + 0.02, evaluations=1000, seed=0)
    cold = plan(targets, "left", evaluations=1000, seed=0)
    assert warm.mean_error_m < cold.mean_error_m
    assert warm.mean_error_m < 2e-3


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
