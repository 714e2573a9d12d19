"""A played clip through the actuator path: the arm draws the clip's strokes, no others, on an even schedule.

The clip is streamed through the real ``JointLimiter`` at the command rate, as the servo driver
does, and the joint's commanded path is compared with the clip's own.
"""
from __future__ import annotations

import random
import threading

import can
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common.can.io import FixedRateLoop
from common.config import load_config
from common.joints import ARM_JOINTS, BY_NAME, JOINTS, WHEELS
from evaluation.fidelity import procrustes, resample_by_arc_length, view_of_robot
from evaluation.playback import commanded
from motion_cpu.actuation.limiter import JointLimiter
from motion_cpu.actuation.player import Player
from motion_cpu.planning.clip import Clip
from motion_cpu.actuation.servo_driver import ServoDriver
from motion_cpu.planning import kinematics

PERIOD_S = 0.01
ARM = ARM_JOINTS["right"]


def up_down_clip(strokes: int = 4, stroke_s: float = 0.55, amplitude_rad: float = 0.17) -> Clip:
    """A hand going up and down (shoulder pitch), configurations every ~0.1 s, linear between them."""
    times = np.arange(0.0, strokes * stroke_s + 1e-9, 0.1)
    pitch = 0.5 + amplitude_rad * np.sin(np.pi * times / stroke_s)
    traj = np.stack([pitch, np.full_like(times, 0.1), np.full_like(times, -0.07), np.full_like(times, 1.9)], axis=-1)
    return Clip("right", traj, times)


def follow(clip: Clip, phase_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The commanded arm joints (k, 4) while the clip plays, one limiter per joint as the driver has."""
    t = np.arange(-0.2 + phase_s, clip.duration_s + 0.4, PERIOD_S)
    return t, commanded("right", np.array([clip.at(x) for x in t]), PERIOD_S)


def reversals(x: np.ndarray, deadband: float) -> int:
    """How often a signal turns back by more than ``deadband``."""
    turns, direction, extreme = 0, 0, x[0]
    for v in x[1:]:
        if direction == 0:
            if abs(v - extreme) > deadband:
                direction, extreme = (1 if v > extreme else -1), v
        elif (v - extreme) * direction > 0:
            extreme = v
        elif abs(v - extreme) > deadband:
            turns, direction, extreme = turns + 1, -direction, v
    return turns


def test_a_clip_that_starts_from_rest_sets_off_the_way_it_goes():
    clip = up_down_clip()
    t, q = follow(clip)
    pitch = q[:, 0]
    moved = np.flatnonzero(np.abs(pitch - pitch[0]) > 1e-3)
    assert len(moved), "the joint never moved"
    # The clip goes up first; a run-up backwards would be a stroke the person never made.
    assert pitch[moved[0]] > pitch[0], f"set off downwards to {pitch[moved[0]]:.4f} from {pitch[0]:.4f}"
    first_stroke = pitch[t <= 0.275]  # up to the clip's first peak
    assert first_stroke.min() >= pitch[0] - 0.002, f"backed {pitch[0] - first_stroke.min():.3f} rad away first"


@pytest.mark.parametrize("phase_s", [0.0, 0.003, 0.0065])
def test_the_arm_draws_the_clip_s_strokes_and_no_others(phase_s):
    clip = up_down_clip()
    t, q = follow(clip, phase_s)
    want = np.array([clip.at(x)[0] for x in t])
    assert reversals(want, 0.01) == 4
    assert reversals(q[:, 0], 0.01) == 4
    # The hand's path as the person would see it, against the clip's own (eq. of the fidelity module).
    inside = (t >= 0.0) & (t <= clip.duration_s + 0.15)
    played = resample_by_arc_length(view_of_robot(kinematics.forward("right", q[inside])))
    planned = resample_by_arc_length(view_of_robot(kinematics.forward("right", np.array([clip.at(x) for x in t[inside]]))))
    disparity, _, _ = procrustes(planned, played)
    assert disparity <= 0.05, f"disparity {disparity:.3f}"


def test_the_fixed_rate_loop_schedules_ticks_one_period_apart_however_late_they_run():
    now = [0.0]
    stop = threading.Event()
    loop = FixedRateLoop(100.0, stop, max_lag_s=0.5, clock=lambda: now[0])
    late = iter([0.0, 0.004, 0.0, 0.012, 0.001, 0.0, 0.007, 0.0])
    scheduled = []
    for _ in loop:
        scheduled.append(loop.scheduled_s)
        now[0] += next(late, None) or 0.0  # the body takes a while ...
        if len(scheduled) == 8:
            stop.set()
        stop.wait = lambda delay: now.__setitem__(0, now[0] + delay)  # ... and the wait sleeps on the fake clock
    assert np.allclose(np.diff(scheduled), 0.01), np.diff(scheduled)


def test_the_driver_samples_its_source_on_the_loop_s_schedule_not_when_the_tick_ran(request):
    seen = []
    bus = can.Bus(interface="virtual", channel=f"sched-{request.node.name}")
    driver = ServoDriver(bus, load_config(environ={}).can, lambda now: seen.append(now) or {}, clock=lambda: 5.0)
    try:
        driver.step(5.0073, gap_s=0.0173, scheduled_s=5.0)
        driver.step(5.0101, gap_s=0.0028, scheduled_s=5.01)
    finally:
        bus.shutdown()
    assert seen == [5.0, 5.01]
    report = driver.loop_report()
    assert report["late_ms_max"] == pytest.approx(7.3, abs=0.01) and report["gap_ms_max"] == pytest.approx(17.3, abs=0.01)


def test_a_joint_still_moving_away_needs_longer_to_reach_a_pose_than_one_at_rest_there():
    elbow = BY_NAME["r_elbow"]
    at_rest, moving_away = JointLimiter([elbow], PERIOD_S), JointLimiter([elbow], PERIOD_S)
    at_rest.reset({"r_elbow": 1.4})
    moving_away.reset({"r_elbow": 1.9})
    while moving_away.commanded["r_elbow"] > 1.4:  # on its way back to rest at 0.3, at speed
        moving_away.step({"r_elbow": 0.3})
    assert moving_away.velocities["r_elbow"] < -1.0
    assert moving_away.time_to_reach({"r_elbow": 1.9}) > at_rest.time_to_reach({"r_elbow": 1.9}) + 0.3


def test_a_clip_played_while_the_arm_still_returns_starts_where_it_begins():
    from motion_cpu.actuation.arbiter import Arbiter

    arbiter = Arbiter()
    limiters = {n: JointLimiter([BY_NAME[n]], PERIOD_S) for n in ARM}
    clip = up_down_clip()
    first = dict(zip(ARM, clip.at(0.0)))
    for name, lim in limiters.items():
        lim.reset({name: first[name]})
    now = 0.0

    def cycle() -> dict[str, float]:
        wanted = arbiter(now)
        return {n: lim.step(wanted)[n] for n, lim in limiters.items()}

    for _ in range(25):  # the last clip ended: the arm is freed and heads back to rest
        cycle()
        now += PERIOD_S
    assert limiters["r_elbow"].velocities["r_elbow"] < -1.0
    player = Player(arbiter, lambda: {n: lim.commanded[n] for n, lim in limiters.items()},
                    lambda goal: max(limiters[n].time_to_reach({n: v}) for n, v in goal.items()))
    player.play("test", [(clip, 0.0)], now)
    start = now + player.last_approach_s
    while now < start:
        q = cycle()
        now += PERIOD_S
    error = max(abs(q[n] - first[n]) for n in ARM)
    assert error < 0.01, f"the clip started {error:.3f} rad away from its first configuration"


def test_a_clip_within_the_joint_limits_is_followed_exactly_every_joint_in_step():
    fast = up_down_clip()
    assert max(fast.limit_ratios()) > 1.0  # as demonstrated, it asks too much of the shoulder
    clip = fast.slowed(fast.slowdown_for_limits())
    assert max(clip.limit_ratios()) <= 1.0 + 1e-3
    t, q = follow(clip)
    want = np.array([clip.at(x) for x in t])
    assert np.abs(q - want).max() < 1e-9, f"off the clip by {np.abs(q - want).max():.2e} rad"


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), index=st.integers(0, len(JOINTS) + len(WHEELS) - 1))
def test_a_limiter_at_rest_answers_as_the_full_step_would(seed, index):
    """The at-rest shortcut (no generator while nothing changes) gives the full path's stream exactly."""
    rng = random.Random(seed)
    j = (*JOINTS, *WHEELS)[index]
    fast, full = JointLimiter([j], 0.01), JointLimiter([j], 0.01)
    goal, rests, a, b = 0.0, 0, [], []
    for _ in range(1500):
        if rng.random() < 0.01:
            goal = 0.0 if rng.random() < 0.3 else (rng.uniform(j.lower_rad, j.upper_rad) if j.group != "base"
                                                   else rng.uniform(-4.0, 4.0))
        rests += fast._resting
        a.append(fast.step({j.name: goal})[j.name])
        full._resting = False  # never the shortcut
        b.append(full.step({j.name: goal})[j.name])
    assert rests >= 10  # the shortcut ran
    assert a == b
