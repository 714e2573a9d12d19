"""The arbiter: channels have one owner; free channels rest or hold; a failing request frees its channel."""
from __future__ import annotations

from common.joints import NEUTRAL_POSE_RAD
from motion_cpu.actuation.arbiter import Arbiter, Channel, pose


def test_channels_are_independent_and_free_ones_rest():
    arb = Arbiter()
    arb.claim("search", Channel.HEAD, pose({"head_pan": 0.7, "r_elbow": 2.0}))
    arb.claim("interaction", Channel.RIGHT_ARM, pose({"r_elbow": 1.5}))
    out = arb(0.0)
    assert out["head_pan"] == 0.7
    assert out["r_elbow"] == 1.5            # a head request cannot move an arm joint
    assert out["l_elbow"] == NEUTRAL_POSE_RAD["l_elbow"]
    assert out["r_wheel"] == 0.0 and out["l_wheel"] == 0.0


def test_release_frees_only_the_owners_channels():
    arb = Arbiter()
    arb.claim("search", Channel.HEAD, pose({"head_pan": 0.7}))
    arb.claim("interaction", Channel.RIGHT_ARM, pose({"r_elbow": 1.5}))
    arb.release("search")
    assert arb.owner(Channel.HEAD) is None and arb.owner(Channel.RIGHT_ARM) == "interaction"
    assert arb(0.0)["head_pan"] == NEUTRAL_POSE_RAD["head_pan"]


def test_hold_keeps_free_channels_at_the_measured_pose_until_rest():
    arb = Arbiter()
    arb.hold({"head_pan": 0.4, "r_elbow": None})
    assert arb(0.0)["head_pan"] == 0.4
    assert arb(0.0)["r_elbow"] == NEUTRAL_POSE_RAD["r_elbow"]
    arb.rest()
    assert arb(0.0)["head_pan"] == NEUTRAL_POSE_RAD["head_pan"]


def test_a_failing_request_releases_its_channel_and_the_rest_continue():
    arb = Arbiter()

    def broken(_now):
        raise RuntimeError("bug")
    arb.claim("search", Channel.HEAD, broken)
    arb.claim("interaction", Channel.RIGHT_ARM, pose({"r_elbow": 1.5}))
    out = arb(0.0)
    assert out["r_elbow"] == 1.5 and out["head_pan"] == NEUTRAL_POSE_RAD["head_pan"]
    assert arb.owner(Channel.HEAD) is None and arb.request_errors == 1


def test_the_head_holds_still_while_a_gesture_is_cut_and_follows_between():
    from motion_cpu.behaviour.steady_head import SteadyHead
    target = {"head_pan": 0.1}
    busy = [False]
    head = SteadyHead(lambda _t: dict(target), lambda: busy[0])
    assert head(0.0) == {"head_pan": 0.1}
    busy[0] = True
    target["head_pan"] = 0.5
    assert head(0.1) == {"head_pan": 0.1}  # frozen while the person draws
    busy[0] = False
    assert head(0.2) == {"head_pan": 0.5}
