"""Timing a motion against the joints' limits (TOPP-RA, tracking the person's clock), and the report's reach axes."""
from __future__ import annotations

import numpy as np

from motion_cpu.planning.clip import Clip
from motion_cpu.planning.timing import time_motion


def _swing(amplitude_rad: float, duration_s: float, m: int = 17) -> tuple[np.ndarray, np.ndarray]:
    """A shoulder swing out and back (m, 4), at rest at both ends, the person's minimum-jerk tempo."""
    tau = np.linspace(0.0, 1.0, m)
    q = np.tile([0.9, 0.3, 0.0, 1.2], (m, 1))
    q[:, 0] += amplitude_rad * np.sin(np.pi * tau) ** 2
    return q, tau * duration_s


def test_a_motion_within_the_limits_keeps_the_person_s_clock():
    q, t = _swing(0.3, 2.0)
    timing = time_motion("right", q, t)
    assert timing.method == "toppra" and timing.too_fast == 1.0
    assert timing.lateness < 0.05 and max(timing.clip.limit_ratios()) <= 1.0
    # It passes every configuration, at about the person's time.
    for qi, ti in zip(q, t):
        assert np.max(np.abs(timing.clip.at(ti) - qi)) < 0.03


def test_a_motion_too_fast_is_played_late_never_beyond_a_limit():
    q, t = _swing(1.5, 0.6)
    timing = time_motion("right", q, t)
    assert timing.too_fast > 1.5 and timing.lateness > 0.3 and timing.duration_ratio > 1.3
    assert max(timing.clip.limit_ratios()) <= 1.0
    # Uniform slowing of the same motion needs at least as long (the timing tracks the clock instead).
    uniform = Clip("right", q, t)
    assert timing.clip.duration_s <= uniform.slowed(uniform.slowdown_for_limits()).duration_s + 0.1


def test_the_report_draws_the_robot_path_on_the_arm_s_reach(tmp_path):
    import matplotlib.pyplot as plt

    from hubot.report.figures import reach_axes
    from motion_cpu.planning import reach

    region = reach.region("left", 0.22)
    fig, ax = plt.subplots()
    reach_axes(ax, "left", np.array([[0.22, 0.2, 0.6], [0.22, 0.3, 0.7]]))
    y0, y1, z0, z1 = region.extent_m()
    # Fixed axes: the whole reach, whatever the path's own size.
    assert ax.get_xlim()[0] < y0 and ax.get_xlim()[1] > y1 and ax.get_ylim()[0] < z0 and ax.get_ylim()[1] > z1
    fig.savefig(tmp_path / "reach.png")
    plt.close(fig)
