"""The sim's servo nodes on an explicit clock: clamping, watchdog hold, latched e-stop, bad frames."""
from __future__ import annotations

import can
import numpy as np
import pytest

from common.can import protocol as proto
from common.joints import BY_NAME, JOINTS
from sim.servo_bank import ServoBank

TIMEOUT_S = 0.06
IDX = {j.name: i for i, j in enumerate(JOINTS)}


@pytest.fixture
def bank():
    return ServoBank(TIMEOUT_S)


def targets(bank):
    return bank.setpoints()[0]


def test_commands_are_clamped_to_the_joint_limits(bank):
    elbow = BY_NAME["r_elbow"]
    bank.handle(proto.encode_command(elbow.node_id, 3.0, 1.0, 1), now_s=0.0)
    assert targets(bank)[IDX["r_elbow"]] == pytest.approx(elbow.upper_rad)
    assert bank.nodes[elbow.node_id].clamped
    bank.handle(proto.encode_command(elbow.node_id, -1.0, 1.0, 2), now_s=0.01)
    assert targets(bank)[IDX["r_elbow"]] == pytest.approx(elbow.lower_rad)
    bank.handle(proto.encode_command(elbow.node_id, 1.0, 1.0, 3), now_s=0.02)
    assert targets(bank)[IDX["r_elbow"]] == pytest.approx(1.0, abs=1e-4) and not bank.nodes[elbow.node_id].clamped


def test_velocity_limit_never_exceeds_the_servos_own(bank):
    node = BY_NAME["r_shoulder_pitch"]
    bank.handle(proto.encode_command(node.node_id, 1.0, 50.0, 1), now_s=0.0)
    assert bank.setpoints()[1][IDX["r_shoulder_pitch"]] == pytest.approx(node.max_velocity_rad_s)


def test_watchdog_holds_the_measured_position_when_commands_stop(bank):
    nid = BY_NAME["r_shoulder_pitch"].node_id
    bank.handle(proto.encode_command(nid, 2.0, 1.0, 1), now_s=0.0)
    measured = np.zeros(len(JOINTS))
    measured[IDX["r_shoulder_pitch"]] = 0.7
    bank.tick(TIMEOUT_S * 0.9, measured)
    assert not bank.nodes[nid].watchdog_hold
    bank.tick(TIMEOUT_S * 1.1, measured)
    assert bank.nodes[nid].watchdog_hold
    assert bank.nodes[nid].hold_after_s == pytest.approx(TIMEOUT_S * 1.1)  # measured on the servo's clock
    assert targets(bank)[IDX["r_shoulder_pitch"]] == pytest.approx(0.7)  # holds where it is, not where it was going
    assert nid in bank.take_changed()
    frames = [proto.decode(m) for m in bank.state_frames(measured, np.zeros(len(JOINTS)))]
    assert next(f for f in frames if f.node_id == nid).watchdog_hold
    bank.handle(proto.encode_command(nid, 1.0, 1.0, 2), now_s=1.0)
    assert not bank.nodes[nid].watchdog_hold  # a fresh command resumes


def test_estop_latches_until_released(bank):
    nid = BY_NAME["r_elbow"].node_id
    measured = np.full(len(JOINTS), 0.2)
    bank.tick(0.0, measured)
    bank.handle(proto.encode_estop(True, 1), now_s=0.0)
    bank.handle(proto.encode_command(nid, 2.0, 1.0, 1), now_s=0.01)
    assert targets(bank)[IDX["r_elbow"]] == pytest.approx(0.2)
    assert bank.counters.commands_during_estop == 1
    for m in bank.state_frames(measured, np.zeros(len(JOINTS))):
        assert proto.decode(m).estop_latched
    assert {proto.decode(m).state for m in bank.heartbeat_frames()} == {proto.HB_ESTOP}
    bank.handle(proto.encode_estop(False, 2), now_s=0.02)
    assert not bank.estop
    bank.handle(proto.encode_command(nid, 2.0, 1.0, 2), now_s=0.03)
    assert targets(bank)[IDX["r_elbow"]] == pytest.approx(2.0, abs=1e-4)


def test_malformed_frames_are_counted_and_change_nothing(bank):
    before = targets(bank).copy()
    bad = [can.Message(arbitration_id=0x203, data=b"\x01", is_extended_id=False),
           can.Message(arbitration_id=0x555, data=bytes(8), is_extended_id=False),
           can.Message(arbitration_id=0x203, data=bytes(5), is_extended_id=True)]
    for m in bad:
        bank.handle(m, now_s=0.0)
    assert bank.counters.rejected == 3
    assert np.array_equal(targets(bank), before)
