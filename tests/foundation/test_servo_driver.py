"""The servo driver on an explicit clock: liveness, e-stop, re-seeding after pauses, foreign and forged frames.

The driver is stepped by hand (``step(now_s, gap_s)``) and fed servo frames through
``handle``; what it sends is read back from a second virtual bus.
"""
from __future__ import annotations

import itertools

import can
import pytest

from common.can import protocol as proto
from common.config import load_config
from common.joints import BY_NAME, JOINTS, WHEELS
from motion_cpu.actuation import bus_watch as bw
from motion_cpu.actuation.servo_driver import ServoDriver

CFG = load_config(environ={}).can
DT = 1.0 / CFG.command_rate_hz
HB_TIMEOUT_S = CFG.heartbeat_timeout_ms / 1000.0
ELBOW = BY_NAME["r_elbow"]


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class Rig:
    """A driver stepped by hand, the servos' side played by the test, the bus read back."""

    def __init__(self, channel: str, wanted: dict[str, float] | None = None) -> None:
        self.clock = Clock()
        self.tx_bus = can.Bus(interface="virtual", channel=channel)
        self.monitor = can.Bus(interface="virtual", channel=channel)
        self.events: list[tuple[str, dict]] = []
        self.wanted = dict(wanted or {})
        self.driver = ServoDriver(self.tx_bus, CFG, lambda now: self.wanted,
                                  emit=lambda kind, **d: self.events.append((kind, d)), clock=self.clock)
        self.positions = {j.name: 0.0 for j in JOINTS}
        self.hold = {j.node_id: False for j in (*JOINTS, *WHEELS)}
        self.estop_latched = False
        self.counters = {j.node_id: itertools.count(1) for j in (*JOINTS, *WHEELS)}  # each servo counts its own
        self.silent: set[int] = set()

    def servo_frames(self) -> None:
        """One state and one heartbeat from every servo that is not silent."""
        t = self.clock.t
        for j in JOINTS:
            if j.node_id in self.silent:
                continue
            n = next(self.counters[j.node_id])
            self.driver.handle(proto.encode_state(j.node_id, self.positions[j.name], 0.0, watchdog_hold=self.hold[j.node_id],
                                                  estop_latched=self.estop_latched, clamped=False, counter=n), t)
            self.driver.handle(proto.encode_heartbeat(j.node_id, proto.HB_OPERATIONAL, n), t)
        for w in WHEELS:
            if w.node_id in self.silent:
                continue
            n = next(self.counters[w.node_id])
            self.driver.handle(proto.encode_wheel_state(w.node_id, 0.0, watchdog_hold=self.hold[w.node_id],
                                                        estop_latched=self.estop_latched, clamped=False, counter=n), t)
            self.driver.handle(proto.encode_heartbeat(w.node_id, proto.HB_OPERATIONAL, n), t)

    def cycle(self, n: int = 1, follow: bool = True) -> list:
        """``n`` command periods: servo frames, one driver step; the decoded frames it sent.

        With ``follow`` the servos reach each commanded position at once (a perfect servo).
        """
        out = []
        for _ in range(n):
            self.servo_frames()
            self.driver.step(self.clock.t, DT)
            self.clock.t += DT
            frames = self.sent()
            if follow:
                for f in commands(frames):
                    if isinstance(f, proto.JointCommandFrame):
                        self.positions[proto.BUS_NODES[f.node_id].name] = f.position_rad
            out += frames
        return out

    def sent(self) -> list:
        out = []
        while (m := self.monitor.recv(0)) is not None:
            out.append(proto.decode(m))
        return out

    def close(self) -> None:
        self.tx_bus.shutdown()
        self.monitor.shutdown()


@pytest.fixture
def rig(request):
    r = Rig(f"driver-{request.node.name}", {"r_elbow": 1.0})
    yield r
    r.close()


def commands(frames, node=None):
    return [f for f in frames if isinstance(f, (proto.JointCommandFrame, proto.WheelCommandFrame))
            and (node is None or f.node_id == node)]


def test_every_command_carries_the_session_chosen_at_start(rig):
    frames = rig.cycle(5)
    assert 1 <= rig.driver.session <= 0xFFFF
    assert {f.session for f in commands(frames)} == {rig.driver.session}
    assert {f.node_id for f in commands(frames)} == {j.node_id for j in (*JOINTS, *WHEELS)}


def test_the_stream_stays_within_the_velocity_limit(rig):
    frames = commands(rig.cycle(150), ELBOW.node_id)
    steps = [abs(b.position_rad - a.position_rad) for a, b in zip(frames, frames[1:])]
    assert max(steps) <= ELBOW.max_velocity_rad_s * DT + 2e-4  # quantised to 1e-4 rad on the bus
    assert frames[-1].position_rad == pytest.approx(1.0, abs=1e-3)


def test_a_servo_whose_heartbeat_stops_is_lost_and_not_streamed_to(rig):
    rig.cycle(5)
    rig.silent.add(ELBOW.node_id)
    frames = rig.cycle(int(HB_TIMEOUT_S / DT) + 3)
    assert not rig.driver.joints_report(rig.clock.t)["r_elbow"]["alive"]
    assert any(k == "servo_lost" and "r_elbow" in d["joints"] for k, d in rig.events)
    assert commands(rig.cycle(5), ELBOW.node_id) == []  # no stream to a dead servo
    assert commands(frames[-len(JOINTS) - len(WHEELS):], BY_NAME["head_pan"].node_id)  # the others still get theirs


def test_a_returning_servo_is_an_event_and_restarts_from_where_it_is(rig):
    rig.cycle(60)  # the elbow has moved towards 1.0
    rig.silent.add(ELBOW.node_id)
    rig.cycle(int(HB_TIMEOUT_S / DT) + 3)
    rig.positions["r_elbow"] = 0.2  # it rebooted elsewhere
    rig.silent.discard(ELBOW.node_id)
    rig.clock.t += 1.0  # past the event period
    first = commands(rig.cycle(bw.TRUST_FRAMES + 1), ELBOW.node_id)  # it streams again once its states agree
    assert any(k == "servo_back" for k, _ in rig.events)
    assert first and abs(first[0].position_rad - 0.2) < 0.01  # from the measured pose, no jump


def test_estop_frame_first_then_no_command_and_a_repeat_at_heartbeat_rate(rig):
    rig.cycle(5)
    rig.driver.engage_estop()
    frames = rig.sent()
    assert isinstance(frames[0], proto.EStopFrame) and frames[0].engage and frames[0].session == rig.driver.session
    # The servos' states do not show the latch (say the EStop frame was lost): the driver must stop on its own.
    later = rig.cycle(int(1.0 / DT))  # one second under e-stop
    assert commands(later) == [], "the driver kept streaming under e-stop"
    repeats = [f for f in later if isinstance(f, proto.EStopFrame) and f.engage]
    assert abs(len(repeats) - CFG.heartbeat_rate_hz) <= 1


def test_release_restarts_from_the_measured_pose(rig):
    rig.cycle(30)
    rig.driver.engage_estop()
    rig.estop_latched = True
    rig.positions["r_elbow"] = 0.35  # where the servo stopped
    rig.cycle(20)
    rig.driver.release_estop()
    rig.estop_latched = False
    frames = rig.sent()
    assert isinstance(frames[0], proto.EStopFrame) and not frames[0].engage
    assert frames[0].session == rig.driver.session
    first = commands(rig.cycle(1), ELBOW.node_id)[0]
    assert first.position_rad == pytest.approx(0.35, abs=ELBOW.max_acceleration_rad_s2 * DT * DT + 2e-4)


def test_a_pause_longer_than_the_watchdog_restarts_from_the_measured_pose(rig):
    rig.cycle(40)
    rig.positions["r_elbow"] = 0.5  # the servo held here while the controller was stopped
    rig.clock.t += 2.0  # SIGSTOP ... SIGCONT
    rig.servo_frames()
    rig.driver.step(rig.clock.t, 2.0)
    first = commands(rig.sent(), ELBOW.node_id)[0]
    assert first.position_rad == pytest.approx(0.5, abs=0.01)
    assert any(k == "stream_paused" for k, _ in rig.events)


@pytest.mark.parametrize("gap_factor", [1.2, 1.9])
def test_a_gap_just_past_the_watchdog_is_a_pause_too(rig, gap_factor):
    # Between the servo watchdog (60 ms) and twice that the servos held all the same: the stream must
    # restart from where they are, not carry on from where it was.
    rig.cycle(40)
    before = rig.positions["r_elbow"]
    rig.positions["r_elbow"] = before - 0.05  # where the elbow held
    gap = gap_factor * CFG.watchdog_timeout_ms / 1000.0
    rig.clock.t += gap - DT
    rig.servo_frames()
    rig.driver.step(rig.clock.t, gap)
    first = commands(rig.sent(), ELBOW.node_id)[0]
    assert any(k == "stream_paused" for k, _ in rig.events)
    assert first.position_rad == pytest.approx(before - 0.05, abs=2e-4)


def test_a_heartbeat_counter_that_breaks_again_and_again_is_a_second_source_and_a_safe_hold(rig):
    rig.cycle(10)
    for k in range(bw.SEQUENCE_BREAKS_FORGED + 1):  # states stay clean: only the heartbeats have two sources
        rig.driver.handle(proto.encode_heartbeat(ELBOW.node_id, proto.HB_OPERATIONAL, 200 + 7 * k), rig.clock.t)
        rig.cycle(1)
    assert rig.driver.safe_hold and rig.driver.hold_reason == "forged_frames"
    assert any(k == "forged_state" and "heartbeat" in d["reason"] for k, d in rig.events)


def test_a_servo_that_held_on_its_watchdog_restarts_from_where_it_is(rig):
    rig.cycle(10)
    held_at = rig.positions["r_elbow"]
    rig.cycle(10, follow=False)  # the commands stop reaching the elbow; the stream goes on towards 1.0
    rig.hold[ELBOW.node_id] = True  # its watchdog tripped where it stood
    first = commands(rig.cycle(1), ELBOW.node_id)[0]
    assert first.position_rad == pytest.approx(held_at, abs=0.01)


def test_nan_from_the_source_keeps_the_last_good_target(rig):
    rig.cycle(100)
    rig.wanted["r_elbow"] = float("nan")
    rig.wanted["no_such_joint"] = 1.0
    frames = commands(rig.cycle(20), ELBOW.node_id)
    assert all(f.position_rad == pytest.approx(1.0, abs=1e-3) for f in frames)
    assert rig.driver.rejected_targets == 40


def test_a_foreign_command_latches_the_estop_and_only_the_operator_releases_it_once_the_bus_is_quiet(rig):
    rig.cycle(30)
    for k in range(50):  # a forger that copied the session from one observed frame
        rig.driver.handle(proto.encode_command(ELBOW.node_id, 3.0, 1.0, k, session=rig.driver.session), rig.clock.t)
    assert rig.driver.foreign_frames["JointCommand"] == 50
    assert rig.driver.estop and rig.driver.estop_source == "attack"
    engages = [f for f in rig.sent() if isinstance(f, proto.EStopFrame) and f.engage]
    assert engages and engages[0].session == rig.driver.session  # the latch went out on the bus at once
    foreign = [d for k, d in rig.events if k == "foreign_frame"]
    assert len(foreign) == 1 and foreign[0]["count"] == 1
    held_at = rig.positions["r_elbow"]
    assert 0.05 < held_at < 0.95  # still on its way to 1.0
    assert commands(rig.cycle(20)) == []  # latched: no command to any servo
    done, why = rig.driver.release_estop()
    assert not done and "foreign frames" in why and rig.driver.estop  # the attacker spoke just now
    rig.clock.t += rig.driver.safety.safe_hold_quiet_s + 0.1
    rig.cycle(1)
    foreign = [d for k, d in rig.events if k == "foreign_frame"]
    assert len(foreign) == 2 and foreign[1]["count"] == 49 and foreign[1]["total"] == 50
    assert rig.driver.release_estop() == (True, "released")
    first = commands(rig.cycle(1), ELBOW.node_id)[0]
    assert first.position_rad == pytest.approx(held_at, abs=ELBOW.max_velocity_rad_s * DT + 2e-4)  # no jump
    assert commands(rig.cycle(30), ELBOW.node_id)[-1].position_rad > held_at + 0.1  # follows the source again


def test_a_forger_who_keeps_sending_keeps_the_estop_latched(rig):
    rig.cycle(10)
    rig.driver.handle(proto.encode_command(ELBOW.node_id, 3.0, 1.0, 0, session=rig.driver.session), rig.clock.t)
    rig.clock.t += rig.driver.safety.safe_hold_quiet_s + 0.1
    assert rig.driver.release_estop()[0]
    rig.cycle(2)
    # A forged release with the copied session is itself an attack: the latch comes back at once.
    rig.driver.handle(proto.encode_estop(False, 7, session=rig.driver.session), rig.clock.t)
    assert rig.driver.estop and rig.driver.estop_source == "attack"
    assert any(isinstance(f, proto.EStopFrame) and f.engage for f in rig.sent())
    assert commands(rig.cycle(5)) == []


def test_another_nodes_estop_engage_is_mirrored_not_taken_for_an_attack(rig):
    rig.cycle(5)
    rig.driver.handle(proto.encode_estop(True, 1, session=0x1234), rig.clock.t)
    assert rig.driver.estop and rig.driver.estop_source == "bus"
    assert rig.driver.release_estop() == (True, "released")  # no attacker: the operator may release at once


def test_forged_states_never_become_the_measured_pose(rig):
    rig.cycle(5)
    for k in range(20):
        rig.servo_frames()  # the real servos, at 0.0
        rig.driver.handle(proto.encode_state(ELBOW.node_id, 2.0, 0.0, watchdog_hold=False, estop_latched=False,
                                             clamped=False, counter=k), rig.clock.t)
        rig.clock.t += DT
    assert rig.driver.measured()["r_elbow"] == pytest.approx(rig.positions["r_elbow"])
    assert rig.positions["r_elbow"] < 1.0
    assert rig.driver.safe_hold and rig.driver.forged_states > 0
    assert any(k == "forged_state" and d["joints"] == ["r_elbow"] for k, d in rig.events)


def test_an_estop_latched_by_another_node_is_mirrored_and_stops_the_stream(rig):
    rig.cycle(5)
    rig.estop_latched = True  # someone else's EStop frame reached the servos
    frames = rig.cycle(3)
    assert rig.driver.estop and rig.driver.estop_source == "bus"
    assert any(isinstance(f, proto.EStopFrame) and f.engage and f.session == rig.driver.session for f in frames)
    assert commands(rig.cycle(10)) == []
    assert any(k == "estop_latched_elsewhere" for k, _ in rig.events)


def test_an_estop_during_a_command_cycle_is_never_followed_by_a_command(request):
    """The e-stop arrives while a cycle is in flight (here: from inside the source); no command may follow it."""
    rig = Rig(f"driver-{request.node.name}")
    try:
        rig.cycle(5)
        rig.wanted = {"r_elbow": 1.0}

        def source(now_s):
            rig.driver.engage_estop()
            return {"r_elbow": 1.0}
        rig.driver._source = source
        rig.servo_frames()
        rig.driver.step(rig.clock.t, DT)
        frames = rig.sent()
        first_estop = next(i for i, f in enumerate(frames) if isinstance(f, proto.EStopFrame))
        assert commands(frames[first_estop:]) == [], "a command followed the EStop frame"
    finally:
        rig.close()


def test_after_a_bus_outage_the_stream_restarts_from_the_measured_pose(rig, monkeypatch):
    rig.cycle(30)  # the elbow is on its way to 1.0
    held_at = rig.positions["r_elbow"]
    real_send = rig.tx_bus.send

    def broken(msg, timeout=None):
        raise can.CanOperationError("bus down")
    monkeypatch.setattr(rig.tx_bus, "send", broken)
    rig.cycle(20)  # 0.2 s without a frame out: the servos held where they were
    assert rig.driver.send_errors > 0
    monkeypatch.setattr(rig.tx_bus, "send", real_send)
    first = commands(rig.cycle(1), ELBOW.node_id)[0]
    assert first.position_rad == pytest.approx(held_at, abs=ELBOW.max_velocity_rad_s * DT + 1e-3)


def test_an_event_burst_keeps_each_keyed_occurrence_apart():
    """A drive fault's EMCY inside a burst of heartbeat-lost EMCYs keeps its own code (key), not the last one's."""
    from motion_cpu.actuation.bus_watch import EventLimiter
    clock, out = Clock(), []
    events = EventLimiter(lambda kind, **d: out.append((kind, d)), clock=clock)
    for joint, code in (("head_pan", 0x8130), ("r_elbow", 0x8130), ("r_elbow", 0x5000), ("l_gripper", 0x8130)):
        events("emcy", key=code, joints=[joint], code=f"0x{code:04X}")
    clock.t += 1.5
    events.flush()
    codes = sorted((d["code"], tuple(d["joints"])) for kind, d in out if kind == "emcy")
    assert ("0x5000", ("r_elbow",)) in codes, codes
    assert [d["total"] for _, d in out][-1] == 4
