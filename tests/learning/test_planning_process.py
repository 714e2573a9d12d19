"""The planning process that background trials plan in: another process, errors said, closed without a leak."""
from __future__ import annotations

import os

import numpy as np
import pytest

from common.config import Config
from motion_cpu.learning.learner import plan_trial
from motion_cpu.learning.planning_process import PlanningProcess, PlanningProcessError


def test_calls_run_in_another_process_plan_as_in_this_one_and_close_ends_it():
    cfg = Config()
    cfg.ssga2.evaluations = 1000
    t = np.linspace(0.0, 1.5, 45)
    path = np.stack([80 + 30 * np.cos(2 * np.pi * t / 1.5), 60 + 30 * np.sin(2 * np.pi * t / 1.5)], axis=1)
    args = (cfg.ssga2, (160, 120), path, t, "right", None, None, None, 3)
    planning = PlanningProcess()
    try:
        assert planning.run(os.getpid) != os.getpid()
        there, here = planning.run(plan_trial, *args), plan_trial(*args)
        assert there[0].fitness == here[0].fitness and np.array_equal(there[0].trajectory_rad, here[0].trajectory_rad)
        assert there[1] == here[1]  # same seed, same plan, same fitted scale
        with pytest.raises(PlanningProcessError, match="arm"):
            planning.run(plan_trial, *args[:4], "middle", *args[5:])
        assert planning.run(os.getpid) != os.getpid()  # it serves on after a failed call
    finally:
        planning.close()
    assert planning.pid is None
    with pytest.raises(PlanningProcessError, match="closed"):
        planning.run(os.getpid)
