"""The coordinator without processes: modes pin, auto follows suggestions, holds and lost peers win."""
from __future__ import annotations

import pytest

from common.config.behaviour import BehaviourConfig
from common.modes import BehaviourName, Mode
from motion_cpu.actuation.arbiter import Channel
from motion_cpu.behaviour.base import Suggestion
from motion_cpu.behaviour.coordinator import Coordinator
from tests.behaviour.fakes import FakeBehaviour, FakeClock, make_context
from helpers import wait_for

S, I, M, IDLE = BehaviourName.SEARCH, BehaviourName.INTERACTION, BehaviourName.IMITATION, BehaviourName.IDLE


@pytest.fixture
def rig():
    clock = FakeClock()
    ctx, events = make_context(clock, {"head_pan": 0.3})
    behaviours = {
        S: FakeBehaviour(S, ctx, {Channel.HEAD: {"head_pan": 1.0}}),
        I: FakeBehaviour(I, ctx, {Channel.RIGHT_ARM: {"r_elbow": 1.0}}),
        M: FakeBehaviour(M, ctx, {Channel.LEFT_ARM: {"l_elbow": 1.0}}),
    }
    coord = Coordinator(ctx, behaviours, Mode.AUTO, BehaviourConfig(resume_after_s=1.0))
    coord.tick()
    yield coord, behaviours, clock, events, ctx
    coord.close()


def changes(events):
    return [(d["previous"], d["behaviour"], d["reason"]) for k, d in events if k == "behaviour_changed"]


def test_auto_starts_in_search_and_follows_suggestions(rig):
    coord, b, clock, events, _ = rig
    assert coord.behaviour is S
    b[S].suggest = Suggestion(I, "person centred")
    coord.tick()
    assert coord.behaviour is I
    b[I].suggest = Suggestion(M, "novel gesture", payload="G")
    coord.tick()
    assert coord.behaviour is M and b[M].calls[-1] == ("enter", "G")
    assert b[I].calls[-1] == ("exit", None)
    b[M].suggest = Suggestion(I, "trial done")
    coord.tick()
    assert coord.behaviour is I
    assert [c[1] for c in changes(events)] == ["search", "interaction", "imitation", "interaction"]
    assert changes(events)[-1][2] == "trial done"


def test_a_pinned_mode_ignores_suggestions_until_auto_is_put(rig):
    coord, b, clock, events, _ = rig
    coord.request_mode(Mode.SEARCH)
    b[S].suggest = Suggestion(I, "person centred")
    coord.tick()
    assert coord.behaviour is S
    coord.request_mode(Mode.IMITATION)
    assert coord.behaviour is M
    b[M].suggest = Suggestion(I, "trial done")
    coord.tick()
    assert coord.behaviour is M
    coord.request_mode(Mode.AUTO)
    assert coord.behaviour is S  # auto hands control back from the start of its policy


def test_every_change_exits_the_old_and_enters_the_new(rig):
    coord, b, clock, events, _ = rig
    for mode in (Mode.INTERACTION, Mode.IMITATION, Mode.SEARCH, Mode.AUTO, Mode.INTERACTION):
        coord.request_mode(mode)
    for fake in b.values():
        kinds = [k for k, _ in fake.calls]
        # Strictly alternating enter/exit: never entered twice without an exit in between.
        assert all(a != c for a, c in zip(kinds, kinds[1:])), kinds


def test_estop_holds_idle_and_resumes_only_after_the_delay(rig):
    coord, b, clock, events, ctx = rig
    coord.request_mode(Mode.INTERACTION)
    assert ctx.arbiter.owner(Channel.RIGHT_ARM) == "interaction"
    coord.safety.engage()
    coord.tick()
    assert coord.behaviour is IDLE
    assert all(owner is None for owner in ctx.arbiter.owners().values())
    assert ctx.arbiter(clock())["head_pan"] == pytest.approx(0.3)  # free channels hold the measured pose
    assert coord.safety.release() == (True, "released")
    clock.advance(0.5)
    coord.tick()
    assert coord.behaviour is IDLE  # the servos stay where they are for a while after release
    clock.advance(0.6)
    coord.tick()
    assert coord.behaviour is I


def test_a_mode_put_during_the_resume_delay_restarts_at_once(rig):
    coord, b, clock, events, _ = rig
    coord.safety.engage()
    coord.safety.release()
    coord.tick()
    assert coord.behaviour is IDLE
    coord.request_mode(Mode.IMITATION)
    assert coord.behaviour is M


def test_the_safety_alone_idles_the_coordinator_and_a_bus_latch_waits_before_resuming(rig):
    # No tick here: the safety's one callback is what moves the coordinator (a latch from the bus included).
    coord, b, clock, events, ctx = rig
    coord.request_mode(Mode.INTERACTION)
    coord.safety.engage("bus", "r_elbow reports an e-stop latched elsewhere")
    wait_for(lambda: coord.behaviour is IDLE, 5, "the coordinator to idle on the safety's callback")
    assert "latched elsewhere" in coord.summary()["holds"]["estop"]
    assert coord.safety.release() == (True, "released")
    clock.advance(0.5)
    coord.tick()
    assert coord.behaviour is IDLE  # behaviour.resume_after_s applies to a latch from the bus too
    clock.advance(0.6)
    coord.tick()
    assert coord.behaviour is I


def test_suggestions_are_ignored_while_held(rig):
    coord, b, clock, events, _ = rig
    coord.safety.forged("forged_state", "forged_frames")
    b[S].suggest = Suggestion(I, "person centred")
    coord.tick()
    assert coord.behaviour is IDLE


def test_losing_sensing_falls_back_to_search_and_a_pinned_mode_returns(rig):
    coord, b, clock, events, _ = rig
    coord.request_mode(Mode.IMITATION)
    coord.peer("sensing", False)
    assert coord.behaviour is S
    assert changes(events)[-1][2] == "sensing lost"
    coord.peer("sensing", True)
    assert coord.behaviour is M


def test_auto_resumes_by_itself_after_sensing_returns(rig):
    coord, b, clock, events, _ = rig
    b[S].suggest = Suggestion(I, "person centred")
    coord.tick()
    coord.peer("sensing", False)
    assert coord.behaviour is S
    coord.peer("sensing", True)
    b[S].suggest = Suggestion(I, "person centred")
    coord.tick()
    assert coord.behaviour is I


def test_peers_other_than_sensing_change_nothing(rig):
    coord, b, clock, events, _ = rig
    coord.request_mode(Mode.INTERACTION)
    coord.peer("sim", False)
    assert coord.behaviour is I


def test_a_mode_put_after_sensing_is_lost_overrides_the_fallback(rig):
    coord, b, clock, events, _ = rig
    coord.peer("sensing", False)
    assert coord.behaviour is S
    coord.request_mode(Mode.INTERACTION)
    assert coord.behaviour is I  # the operator's put wins over the fallback it came after
    coord.peer("sensing", True)
    assert coord.behaviour is I
