"""Property: whatever the operator and the world do (mode puts, e-stops, lost peers, behaviours that
ask for jumps), the commanded stream never steps past a joint's velocity or acceleration limit."""
from __future__ import annotations

import os
import random

from hypothesis import given, settings, strategies as st

from common.config.behaviour import BehaviourConfig
from common.joints import BY_NAME, JOINTS, NEUTRAL_POSE_RAD, WHEELS
from common.modes import BehaviourName, Mode
from motion_cpu.actuation.arbiter import CHANNEL_JOINTS, Channel
from motion_cpu.actuation.limiter import JointLimiter
from motion_cpu.behaviour.coordinator import Coordinator
from tests.behaviour.fakes import FakeClock, make_context

PERIOD_S = 0.01
TOLERANCE = 1.0 + 1e-6
EVENTS = st.sampled_from(["mode_search", "mode_interaction", "mode_imitation", "mode_auto", "estop", "release",
                          "sensing_lost", "sensing_back", "jump", "wait"])


class JumpingBehaviour:
    """Claims every channel and asks for a new random pose (or wheel speed) whenever told to jump."""

    def __init__(self, name, ctx, rng: random.Random) -> None:
        self.name, self.ctx, self.rng = name, ctx, rng
        self.goal = dict(NEUTRAL_POSE_RAD)

    def jump(self) -> None:
        for j in JOINTS:
            self.goal[j.name] = self.rng.uniform(j.lower_rad - 0.5, j.upper_rad + 0.5)
        for w in WHEELS:
            self.goal[w.name] = self.rng.uniform(-8.0, 8.0)

    def enter(self, now_s, payload=None):
        self.jump()
        for ch in Channel:
            self.ctx.arbiter.claim(self.name.value, ch, lambda _t: self.goal)

    def exit(self, now_s):
        self.ctx.arbiter.release(self.name.value)

    def on_hand(self, s): pass
    def on_human(self, o): pass
    def tick(self, now_s): return None
    def summary(self): return {}


def check_step(prev_p, prev_v, cur, limits_ok: list[str]) -> dict:
    """Finite-difference velocity/acceleration of one period, checked against each joint's limits."""
    v = {}
    for name, p in cur.items():
        joint = BY_NAME.get(name) or next(w for w in WHEELS if w.name == name)
        if joint.group == "base":  # the wheels' command is a velocity
            v[name] = p
            if prev_p is not None:
                acc = abs(p - prev_p[name]) / PERIOD_S
                assert acc <= joint.max_acceleration_rad_s2 * TOLERANCE, (name, acc)
            assert abs(p) <= joint.max_velocity_rad_s * TOLERANCE
            continue
        if prev_p is None:
            continue
        v[name] = (p - prev_p[name]) / PERIOD_S
        assert abs(v[name]) <= joint.max_velocity_rad_s * TOLERANCE, (name, v[name])
        if prev_v is not None and name in prev_v:
            acc = abs(v[name] - prev_v[name]) / PERIOD_S
            assert acc <= joint.max_acceleration_rad_s2 * TOLERANCE, (name, acc)
        assert joint.lower_rad - 1e-9 <= p <= joint.upper_rad + 1e-9
    limits_ok.append("ok")
    return v


@settings(max_examples=int(os.environ.get("HUBOT_PROPERTY_EXAMPLES", "60")), deadline=None)
@given(st.lists(st.tuples(EVENTS, st.integers(min_value=1, max_value=60)), min_size=1, max_size=25),
       st.integers(min_value=0, max_value=2**16))
def test_commanded_stream_stays_within_velocity_and_acceleration_limits(script, seed):
    rng = random.Random(seed)
    clock = FakeClock()
    limiter = JointLimiter(JOINTS + WHEELS, PERIOD_S)
    limiter.reset(NEUTRAL_POSE_RAD)
    measured = dict(NEUTRAL_POSE_RAD)
    ctx, _ = make_context(clock)
    ctx.measured = lambda: dict(measured)
    behaviours = {n: JumpingBehaviour(n, ctx, rng) for n in (BehaviourName.SEARCH, BehaviourName.INTERACTION,
                                                             BehaviourName.IMITATION)}
    coord = Coordinator(ctx, behaviours, Mode.AUTO, BehaviourConfig(resume_after_s=0.1))
    coord.tick()
    estop = False
    prev_p = prev_v = None
    checked: list[str] = []
    for event, cycles in script:
        if event.startswith("mode_"):
            coord.request_mode(Mode(event[5:]))
        elif event == "estop":
            estop = True
            coord.safety.engage()
            coord.tick()
        elif event == "release" and estop:
            estop = False
            limiter.reset(measured)  # the driver re-seeds at the measured pose: servos held there
            prev_p = prev_v = None
            coord.safety.release()
            coord.tick()
        elif event == "sensing_lost":
            coord.peer("sensing", False)
        elif event == "sensing_back":
            coord.peer("sensing", True)
        elif event == "jump":
            for b in behaviours.values():
                b.jump()
        for _ in range(cycles):
            clock.advance(PERIOD_S)
            coord.tick()
            if estop:  # no command is sent under e-stop; the servos hold
                continue
            cur = limiter.step(ctx.arbiter(clock()))
            prev_v = check_step(prev_p, prev_v, cur, checked)
            prev_p = cur
            measured.update({k: v for k, v in cur.items() if k in NEUTRAL_POSE_RAD})
    assert limiter.errors == 0
