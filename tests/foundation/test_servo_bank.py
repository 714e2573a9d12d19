"""The sim's servo nodes on an explicit clock: clamping, watchdog hold, latched e-stop, sessions, wheels, bad frames."""
from __future__ import annotations

import can
import numpy as np
import pytest

from common.can import protocol as proto
from common.joints import BY_NAME, JOINTS, WHEELS
from sim.servo_bank import ServoBank

TIMEOUT_S = 0.06
SESSION_TIMEOUT_S = 0.35
S = 0x1234  # the controller's session in these tests
IDX = {j.name: i for i, j in enumerate(JOINTS)}
R_WHEEL, L_WHEEL = (w.node_id for w in WHEELS)


@pytest.fixture
def bank():
    return ServoBank(TIMEOUT_S, SESSION_TIMEOUT_S)


def targets(bank):
    return bank.setpoints()[0]


def cmd(name, pos, counter=1, session=S, vel=1.0):
    return proto.encode_command(BY_NAME[name].node_id, pos, vel, counter, session=session)


def test_commands_are_clamped_to_the_joint_limits(bank):
    elbow = BY_NAME["r_elbow"]
    bank.handle(cmd("r_elbow", 3.0), now_s=0.0)
    assert targets(bank)[IDX["r_elbow"]] == pytest.approx(elbow.upper_rad)
    assert bank.nodes[elbow.node_id].clamped
    bank.handle(cmd("r_elbow", -1.0, 2), now_s=0.01)
    assert targets(bank)[IDX["r_elbow"]] == pytest.approx(elbow.lower_rad)
    bank.handle(cmd("r_elbow", 1.0, 3), now_s=0.02)
    assert targets(bank)[IDX["r_elbow"]] == pytest.approx(1.0, abs=1e-4) and not bank.nodes[elbow.node_id].clamped


def test_velocity_limit_never_exceeds_the_servos_own(bank):
    node = BY_NAME["r_shoulder_pitch"]
    bank.handle(cmd("r_shoulder_pitch", 1.0, vel=50.0), now_s=0.0)
    assert bank.setpoints()[1][IDX["r_shoulder_pitch"]] == pytest.approx(node.max_velocity_rad_s)


def test_watchdog_holds_the_measured_position_when_commands_stop(bank):
    nid = BY_NAME["r_shoulder_pitch"].node_id
    bank.handle(cmd("r_shoulder_pitch", 2.0), now_s=0.0)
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
    bank.handle(cmd("r_shoulder_pitch", 1.0, 2), now_s=1.0)
    assert not bank.nodes[nid].watchdog_hold  # a fresh command resumes


def test_watchdog_is_timed_from_the_last_command_not_the_first(bank):
    """A servo streamed to for longer than the timeout must not hold while commands keep coming."""
    nid = BY_NAME["r_elbow"].node_id
    measured = np.zeros(len(JOINTS))
    t, period = 0.0, 0.01
    for k in range(30):  # 0.3 s of commands at 100 Hz: five timeouts' worth since the first one
        bank.handle(cmd("r_elbow", 1.0, k), now_s=t)
        bank.tick(t + period * 0.5, measured)
        assert not bank.nodes[nid].watchdog_hold, f"held at t={t:.2f} s while commands kept coming"
        t += period
    bank.tick(t - period + TIMEOUT_S * 1.1, measured)
    assert bank.nodes[nid].watchdog_hold
    assert bank.nodes[nid].hold_after_s == pytest.approx(TIMEOUT_S * 1.1)


def test_estop_latches_until_released(bank):
    nid = BY_NAME["r_elbow"].node_id
    measured = np.full(len(JOINTS), 0.2)
    bank.tick(0.0, measured)
    bank.handle(cmd("r_elbow", 0.2, 0), now_s=0.0)  # the controller's session is obeyed
    bank.handle(proto.encode_estop(True, 1, session=S), now_s=0.0)
    bank.handle(cmd("r_elbow", 2.0, 1), now_s=0.01)
    assert targets(bank)[IDX["r_elbow"]] == pytest.approx(0.2)
    assert bank.counters.commands_during_estop == 1
    for m in bank.state_frames(measured, np.zeros(len(JOINTS))):
        assert proto.decode(m).estop_latched
    assert {proto.decode(m).state for m in bank.heartbeat_frames()} == {proto.HB_ESTOP}
    bank.handle(proto.encode_estop(False, 2, session=S), now_s=0.02)
    assert not bank.estop
    bank.handle(cmd("r_elbow", 2.0, 2), now_s=0.03)
    assert targets(bank)[IDX["r_elbow"]] == pytest.approx(2.0, abs=1e-4)


def test_malformed_frames_are_counted_and_change_nothing(bank):
    before = targets(bank).copy()
    bad = [can.Message(arbitration_id=proto.COMMAND_BASE + 3, data=b"\x01", is_extended_id=False),
           can.Message(arbitration_id=0x555, data=bytes(8), is_extended_id=False),
           can.Message(arbitration_id=proto.COMMAND_BASE + 3, data=bytes(7), is_extended_id=True)]
    for m in bad:
        bank.handle(m, now_s=0.0)
    assert bank.counters.rejected == 3
    assert np.array_equal(targets(bank), before)


# -- the controller session ------------------------------------------------------------------------
def streamed(bank, t_end, session=S, dt=0.01):
    """The controller streams r_elbow=1.0 and both wheels at 1 rad/s until ``t_end``."""
    t, k = 0.0, 0
    while t < t_end:
        bank.handle(cmd("r_elbow", 1.0, k, session), now_s=t)
        for w in (R_WHEEL, L_WHEEL):
            bank.handle(proto.encode_wheel_command(w, 1.0, k, session=session), now_s=t)
        bank.tick(t, np.zeros(len(JOINTS)))
        t, k = t + dt, k + 1
    return t


def test_a_booted_bank_adopts_the_first_session_and_refuses_others_while_commanded(bank):
    t = streamed(bank, 0.1)
    assert bank.session == S
    bank.handle(cmd("r_elbow", 2.5, 9, session=0x9999), now_s=t)
    bank.handle(proto.encode_wheel_command(R_WHEEL, -6.0, 9, session=0x9999), now_s=t)
    assert targets(bank)[IDX["r_elbow"]] == pytest.approx(1.0, abs=1e-4)
    assert bank.wheel_setpoints()[0] == pytest.approx(1.0, abs=1e-3)
    assert bank.counters.refused == 2
    assert bank.counters.reasons == {"wrong session (JointCommand)": 1, "wrong session (WheelCommand)": 1}
    assert bank.session == S


def test_a_new_session_is_adopted_only_once_every_node_holds_and_the_old_one_is_silent(bank):
    t = streamed(bank, 0.1)
    # Only r_elbow and the wheels were commanded; the others still hold from boot. The elbow's
    # watchdog trips first, the wheels' a little later: until all hold, the bank is still commanded.
    bank.handle(proto.encode_wheel_command(R_WHEEL, 1.0, 50, session=S), now_s=t + 0.05)
    bank.tick(t + TIMEOUT_S + 0.01, np.zeros(len(JOINTS)))
    assert bank.nodes[BY_NAME["r_elbow"].node_id].watchdog_hold and not bank.nodes[R_WHEEL].watchdog_hold
    bank.handle(cmd("r_elbow", 2.0, 1, session=0x4242), now_s=t + TIMEOUT_S + 0.02)
    assert bank.session == S and bank.counters.refused == 1
    bank.tick(t + 0.05 + TIMEOUT_S + 0.01, np.zeros(len(JOINTS)))
    assert all(n.watchdog_hold for n in bank.nodes.values())
    # Idle, but the controller spoke less than the session timeout ago (a stall, not a death): still refused.
    bank.handle(cmd("r_elbow", 2.0, 1, session=0x4242), now_s=t + 0.05 + SESSION_TIMEOUT_S * 0.9)
    assert bank.session == S and bank.counters.refused == 2
    bank.handle(cmd("r_elbow", 2.0, 1, session=0x4242), now_s=t + 0.05 + SESSION_TIMEOUT_S * 1.1)
    assert bank.session == 0x4242 and bank.counters.sessions_adopted == 2
    assert targets(bank)[IDX["r_elbow"]] == pytest.approx(2.0, abs=1e-4)


def test_session_zero_is_never_obeyed(bank):
    bank.handle(cmd("r_elbow", 2.0, 1, session=0), now_s=0.0)
    assert bank.session is None and bank.counters.reasons == {"session 0 (JointCommand)": 1}


def test_anyone_may_engage_but_only_the_controller_releases(bank):
    t = streamed(bank, 0.1)
    bank.handle(proto.encode_estop(True, 1, session=0x7777), now_s=t)  # a safety node, or a forger: obeyed
    assert bank.estop
    bank.handle(proto.encode_estop(True, 1, session=S), now_s=t)  # the controller keeps the latch alive
    bank.handle(proto.encode_estop(False, 2, session=0x7777), now_s=t + 0.01)
    assert bank.estop and bank.counters.reasons == {"wrong session (EStop release)": 1}
    bank.handle(proto.encode_estop(False, 3, session=S), now_s=t + 0.02)
    assert not bank.estop
    assert all(n.watchdog_hold for n in bank.nodes.values())  # released: hold until fresh commands


def test_a_latch_whose_controller_went_silent_can_be_released_by_a_new_controller(bank):
    t = streamed(bank, 0.1)
    bank.handle(proto.encode_estop(True, 1, session=S), now_s=t)
    bank.handle(proto.encode_estop(False, 1, session=0x5555), now_s=t + SESSION_TIMEOUT_S * 0.5)
    assert bank.estop  # the controller is alive (it repeats the latch): a stranger cannot release
    bank.handle(proto.encode_estop(False, 2, session=0x5555), now_s=t + SESSION_TIMEOUT_S * 1.1)
    assert not bank.estop and bank.session == 0x5555


def test_wheels_stop_on_their_watchdog_and_under_estop(bank):
    t = streamed(bank, 0.05)
    assert list(bank.wheel_setpoints()) == pytest.approx([1.0, 1.0], abs=1e-3)
    bank.tick(t + TIMEOUT_S * 1.1, np.zeros(len(JOINTS)))
    assert list(bank.wheel_setpoints()) == [0.0, 0.0]
    assert bank.nodes[R_WHEEL].hold_after_s == pytest.approx(TIMEOUT_S * 1.1 + 0.01, abs=0.011)
    bank.handle(proto.encode_wheel_command(R_WHEEL, 3.0, 1, session=S), now_s=t + 0.2)
    assert bank.wheel_setpoints()[0] == pytest.approx(3.0, abs=1e-3)
    bank.handle(proto.encode_estop(True, 1, session=S), now_s=t + 0.21)
    assert list(bank.wheel_setpoints()) == [0.0, 0.0]
    states = [proto.decode(m) for m in bank.state_frames(np.zeros(len(JOINTS)), np.zeros(len(JOINTS)),
                                                          wheel_velocities=np.array([0.0, 0.0]))]
    wheel_states = [f for f in states if isinstance(f, proto.WheelStateFrame)]
    assert {f.node_id for f in wheel_states} == {R_WHEEL, L_WHEEL} and all(f.estop_latched for f in wheel_states)


def test_wheel_commands_are_clamped_to_the_wheel_speed(bank):
    bank.handle(proto.encode_wheel_command(L_WHEEL, -20.0, 1, session=S), now_s=0.0)
    assert bank.wheel_setpoints()[1] == pytest.approx(-WHEELS[1].max_velocity_rad_s)
    assert bank.nodes[L_WHEEL].clamped


def test_wheel_commands_through_the_bank_turn_the_sim_base_and_the_camera_with_it(bank):
    """Differential drive: opposite wheel speeds turn the fixed base in place, r (w_r - w_l) / track per second."""
    import pybullet as p

    from sim.robot import SimRobot
    client = p.connect(p.DIRECT)
    try:
        p.setTimeStep(1 / 240, physicsClientId=client)
        robot = SimRobot(client)
        cam0 = robot.link_position("camera_link")
        hand0 = robot.end_effectors()["right"]
        t, dt = 0.0, 1 / 240
        for k in range(240):  # one second, commands at 100 Hz as the controller sends them
            if k % 2 == 0:
                bank.handle(proto.encode_wheel_command(R_WHEEL, 2.0, k, session=S), now_s=t)
                bank.handle(proto.encode_wheel_command(L_WHEEL, -2.0, k, session=S), now_s=t)
            bank.tick(t, robot.read()[0])
            robot.command_wheels(bank.wheel_setpoints())
            p.stepSimulation(physicsClientId=client)
            robot.drive_base(dt)
            t += dt
        expected_yaw = robot.wheel_radius_m * 4.0 / robot.track_m
        assert robot.base_pose()["yaw_rad"] == pytest.approx(expected_yaw, rel=0.05)
        assert abs(robot.base_pose()["x_m"]) < 1e-3 and abs(robot.base_pose()["y_m"]) < 1e-3  # turned in place
        cam = robot.link_position("camera_link")
        heading = np.arctan2(cam[1], cam[0]) - np.arctan2(cam0[1], cam0[0])
        assert heading == pytest.approx(expected_yaw, rel=0.05)  # the head camera rode along
        assert robot.end_effectors()["right"] == pytest.approx(hand0, abs=1e-3)  # the base frame turned with it
        bank.tick(t + TIMEOUT_S * 1.5, robot.read()[0])  # the commands stop: the watchdog stops the wheels
        robot.command_wheels(bank.wheel_setpoints())
        p.stepSimulation(physicsClientId=client)
        yaw = robot.base_pose()["yaw_rad"]
        for _ in range(24):
            p.stepSimulation(physicsClientId=client)
            robot.drive_base(dt)
        assert robot.base_pose()["yaw_rad"] == pytest.approx(yaw, abs=1e-3)
    finally:
        p.disconnect(client)
