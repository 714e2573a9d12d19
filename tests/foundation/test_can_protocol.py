"""The DBC codec: round trips (joints, wheels, sessions), saturation, and rejection of anything malformed."""
from __future__ import annotations

import math
import random

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common.can import protocol as proto
from common.errors import CanFrameError
from common.joints import JOINTS, WHEELS

NODES = [j.node_id for j in JOINTS]
WHEEL_NODES = [w.node_id for w in WHEELS]


@settings(max_examples=300, deadline=None)
@given(node=st.sampled_from(NODES), pos=st.floats(-3.2, 3.2), vel=st.floats(0, 60), counter=st.integers(0, 1000),
       session=st.integers(0, 0xFFFF))
def test_command_round_trip(node, pos, vel, counter, session):
    frame = proto.decode(proto.encode_command(node, pos, vel, counter, session=session))
    assert isinstance(frame, proto.JointCommandFrame)
    assert frame.node_id == node
    assert frame.position_rad == pytest.approx(pos, abs=1e-4)
    assert frame.max_velocity_rad_s == pytest.approx(vel, abs=1e-3)
    assert frame.counter == counter & 0xFF
    assert frame.session == session


@settings(max_examples=200, deadline=None)
@given(node=st.sampled_from(WHEEL_NODES), vel=st.floats(-30, 30), counter=st.integers(0, 1000),
       session=st.integers(0, 0xFFFF), hold=st.booleans(), estop=st.booleans())
def test_wheel_command_and_state_round_trip(node, vel, counter, session, hold, estop):
    cmd = proto.decode(proto.encode_wheel_command(node, vel, counter, session=session))
    assert isinstance(cmd, proto.WheelCommandFrame)
    assert (cmd.node_id, cmd.counter, cmd.session) == (node, counter & 0xFF, session)
    assert cmd.velocity_rad_s == pytest.approx(vel, abs=1e-3)
    state = proto.decode(proto.encode_wheel_state(node, vel, watchdog_hold=hold, estop_latched=estop, clamped=False,
                                                  counter=counter))
    assert isinstance(state, proto.WheelStateFrame)
    assert (state.watchdog_hold, state.estop_latched, state.counter) == (hold, estop, counter & 0xFF)
    assert state.velocity_rad_s == pytest.approx(vel, abs=1e-3)


def test_wheels_and_joints_cannot_be_confused():
    with pytest.raises(CanFrameError, match="unknown node"):
        proto.encode_command(WHEEL_NODES[0], 0.0, 1.0, 0, session=1)
    with pytest.raises(CanFrameError, match="unknown node"):
        proto.encode_wheel_command(NODES[0], 0.0, 0, session=1)
    with pytest.raises(CanFrameError, match="Session"):
        proto.encode_estop(True, 0, session=0x10000)


@settings(max_examples=300, deadline=None)
@given(node=st.sampled_from(NODES), pos=st.floats(-3.2, 3.2), vel=st.floats(-30, 30),
       hold=st.booleans(), estop=st.booleans(), clamped=st.booleans())
def test_state_round_trip(node, pos, vel, hold, estop, clamped):
    frame = proto.decode(proto.encode_state(node, pos, vel, watchdog_hold=hold, estop_latched=estop, clamped=clamped, counter=3))
    assert isinstance(frame, proto.JointStateFrame)
    assert (frame.node_id, frame.watchdog_hold, frame.estop_latched, frame.clamped) == (node, hold, estop, clamped)
    assert frame.position_rad == pytest.approx(pos, abs=1e-4)
    assert frame.velocity_rad_s == pytest.approx(vel, abs=1e-3)


def test_estop_and_heartbeat_round_trip():
    assert proto.decode(proto.encode_estop(True, 9, session=0xBEEF)) == proto.EStopFrame(engage=True, counter=9, session=0xBEEF)
    assert proto.decode(proto.encode_estop(False, 10, session=7)) == proto.EStopFrame(engage=False, counter=10, session=7)
    hb = proto.decode(proto.encode_heartbeat(5, proto.HB_WATCHDOG_HOLD, 300))
    assert hb == proto.HeartbeatFrame(5, proto.HB_WATCHDOG_HOLD, 300 & 0xFF)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_commands_are_refused_before_the_bus(bad):
    with pytest.raises(CanFrameError, match="finite"):
        proto.encode_command(3, bad, 1.0, 0, session=1)
    with pytest.raises(CanFrameError, match="finite"):
        proto.encode_wheel_command(13, bad, 0, session=1)


def test_out_of_range_positions_saturate_to_the_signal_range():
    assert proto.decode(proto.encode_command(3, 99.0, 1.0, 0, session=1)).position_rad == pytest.approx(3.2767)


@pytest.mark.parametrize("msg, reason", [
    (can.Message(arbitration_id=proto.COMMAND_BASE + 3, data=b"\x00\x01", is_extended_id=False), "expected 7"),
    (can.Message(arbitration_id=proto.COMMAND_BASE + 3, data=bytes(8), is_extended_id=False), "expected 7"),
    (can.Message(arbitration_id=proto.COMMAND_BASE + 3, data=bytes(5), is_extended_id=False), "expected 7"),  # the pre-session layout
    (can.Message(arbitration_id=proto.COMMAND_BASE + 13, data=bytes(7), is_extended_id=False), "expected 5"),
    (can.Message(arbitration_id=0x001, data=bytes(2), is_extended_id=False), "expected 4"),
    (can.Message(arbitration_id=0x123, data=bytes(8), is_extended_id=False), "unknown frame ID"),
    (can.Message(arbitration_id=proto.COMMAND_BASE + 3, data=bytes(5), is_extended_id=True), "extended ID"),
    (can.Message(arbitration_id=proto.COMMAND_BASE + 3, is_remote_frame=True, dlc=5, is_extended_id=False), "remote frame"),
    (can.Message(arbitration_id=proto.COMMAND_BASE + 3, is_error_frame=True, is_extended_id=False), "error frame"),
    (can.Message(arbitration_id=proto.HEARTBEAT_BASE + 3, data=bytes([9, 0]), is_extended_id=False), "not a known state"),
])
def test_malformed_frames_say_what_is_wrong(msg, reason):
    with pytest.raises(CanFrameError, match=reason):
        proto.decode(msg)


def test_thousands_of_random_frames_only_ever_raise_canframeerror():
    rng = random.Random(1234)
    decoded = rejected = 0
    for _ in range(5000):
        ids = [rng.randrange(0, 0x800), rng.choice(NODES + WHEEL_NODES) + rng.choice([proto.STATE_BASE, proto.COMMAND_BASE, proto.HEARTBEAT_BASE]),
               proto.ESTOP_ID]
        msg = can.Message(arbitration_id=rng.choice(ids), data=bytes(rng.randrange(256) for _ in range(rng.randrange(9))),
                          is_extended_id=False)
        try:
            proto.decode(msg)
            decoded += 1
        except CanFrameError:
            rejected += 1
    assert decoded > 100 and rejected > 100  # both paths were exercised


@settings(max_examples=400, deadline=None)
@given(frame_id=st.sampled_from(sorted(m.frame_id for m in proto.database().messages)), seed=st.integers(0, 2**32))
def test_the_shift_and_mask_codec_gives_cantools_own_bytes_and_values(frame_id, seed):
    """The layouts replay the DBC as cantools reads it: the same bytes for any in-range values, the same values back."""
    rng = random.Random(seed)
    reference = proto.database().get_message_by_frame_id(frame_id)
    layout = proto._msg(frame_id)
    values = {}
    for s in reference.signals:
        lo, hi = round((s.minimum - s.offset) / s.scale), round((s.maximum - s.offset) / s.scale)
        raw = rng.choice([lo, hi, rng.randint(lo, hi)])
        values[s.name] = raw * s.scale + s.offset
    assert layout.encode(values) == reference.encode(values, scaling=True, strict=True)
    data = bytes(rng.randrange(256) for _ in range(reference.length))
    got, want = layout.decode(data), reference.decode(data, decode_choices=False, scaling=True)
    assert got.keys() == want.keys()
    assert all(got[k] == pytest.approx(want[k], abs=1e-9) and type(got[k]) is type(want[k]) for k in want), (got, want)


def test_a_value_outside_the_dbc_range_is_refused_by_name():
    with pytest.raises(CanFrameError, match=r"Heartbeat03\.State = 9"):
        proto.encode_heartbeat(3, 9, 0)
