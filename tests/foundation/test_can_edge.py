"""A hostile bus: 10^4 malformed and forged frames against the servo bank and the driver, on the virtual bus.

Nothing crashes, every frame is counted where it belongs, nothing moves that should not,
and memory stays flat (tracemalloc).
"""
from __future__ import annotations

import logging
import random
import time
import tracemalloc

import can
import pytest

from common.can import protocol as proto
from common.can.io import Receiver
from common.config import load_config
from common.errors import CanFrameError
from common.joints import BY_NAME, JOINTS, WHEELS
from helpers import wait_for
from motion_cpu.actuation.servo_driver import ServoDriver
from sim.servo_bank import ServoBank
from test_servo_chain import FakeServoHost

N = 10_000
S = 0x2468
NODES = [j.node_id for j in JOINTS]
WHEEL_NODES = [w.node_id for w in WHEELS]
#: Growth allowed from 40% of a flood (once every kind of frame has been seen) to its end (bytes).
MEMORY_SLACK_B = 64 * 1024
#: Frames still queued on the virtual bus (copies python-can makes for each receiver) are in flight,
#: not held: a loaded machine may leave thousands queued when memory is read.
IN_FLIGHT = [tracemalloc.Filter(False, pattern) for pattern in
             ("*/can/interfaces/virtual.py", "*/can/message.py", "*/copy.py", "*/queue.py")]


_snapshots: list = []


def held_memory_b() -> int:
    """Traced memory (bytes) without the frames still in flight on the virtual bus."""
    snap = tracemalloc.take_snapshot().filter_traces(IN_FLIGHT)
    _snapshots.append(snap)
    return sum(stat.size for stat in snap.statistics("filename"))


def grown_where() -> list[str]:
    """Where memory grew between the last two readings (for the failure message)."""
    return [str(stat) for stat in _snapshots[-1].compare_to(_snapshots[-2], "lineno")[:5]]
#: A 1 Mbit/s bus carries at most ~7,400 frames/s, 2,240 of them ours (docs/can.md): the attacker takes
#: most of the rest.
FLOOD_FRAMES_PER_S = 3000
BASELINE_AT = 2 * N // 5


def malformed(rng: random.Random) -> can.Message:
    while True:
        fid = rng.choice([rng.randrange(0x800), proto.COMMAND_BASE + rng.choice(NODES + WHEEL_NODES), 0x001,
                          proto.STATE_BASE + rng.choice(NODES)])
        m = can.Message(arbitration_id=fid, data=bytes(rng.randrange(256) for _ in range(rng.randrange(9))),
                        is_extended_id=rng.random() < 0.1)
        try:
            proto.decode(m)
        except CanFrameError:
            return m


def wrong_session(rng: random.Random) -> int:
    return rng.choice([s for s in (rng.randrange(1, 0x10000), 0) if s != S])


def forged_controller_frame(rng: random.Random) -> can.Message:
    """A JointCommand, WheelCommand or EStop release with a session other than the controller's."""
    kind = rng.randrange(3)
    if kind == 0:
        return proto.encode_command(rng.choice(NODES), rng.uniform(-3, 3), rng.uniform(0, 60), rng.randrange(256),
                                    session=wrong_session(rng))
    if kind == 1:
        return proto.encode_wheel_command(rng.choice(WHEEL_NODES), rng.uniform(-30, 30), rng.randrange(256),
                                          session=wrong_session(rng))
    return proto.encode_estop(False, rng.randrange(256), session=wrong_session(rng))


def forged_feedback_frame(rng: random.Random) -> can.Message:
    """A JointState or heartbeat claiming to be a servo."""
    if rng.random() < 0.7:
        return proto.encode_state(rng.choice(NODES), rng.uniform(-3, 3), rng.uniform(-30, 30), watchdog_hold=False,
                                  estop_latched=False, clamped=False, counter=rng.randrange(256))
    return proto.encode_heartbeat(rng.choice(NODES), proto.HB_OPERATIONAL, rng.randrange(256))


@pytest.fixture(autouse=True)
def quiet_logs():
    """No log records during the floods: the test harness keeps each one, which would blur the memory figure."""
    logging.disable(logging.WARNING)
    yield
    logging.disable(logging.NOTSET)


@pytest.fixture
def open_bus(request):
    """Opens clients of one virtual bus (each queues every frame it does not read: read them or close it)."""
    channel = f"edge-{request.node.name}"
    opened = []

    def opener() -> can.BusABC:
        opened.append(can.Bus(interface="virtual", channel=channel))
        return opened[-1]
    yield opener
    for b in opened:
        b.shutdown()


def pace(i: int, t0: float) -> None:
    """Hold the flood to the bus's own capacity."""
    if i % 50 == 0:
        delay = t0 + i / FLOOD_FRAMES_PER_S - time.monotonic()
        if delay > 0:
            time.sleep(delay)


def drain(bus: can.BusABC) -> None:
    """The attacker reads the bus too (and learns the controller's session from it)."""
    while bus.recv(0) is not None:
        pass


def flood(rng: random.Random, n: int, shares: tuple[float, float]) -> list[tuple[can.Message, str]]:
    """``n`` hostile frames made beforehand (so the flood's pace is the bus's, not the encoder's), with their kind."""
    out = []
    for _ in range(n):
        r = rng.random()
        if r < shares[0]:
            out.append((malformed(rng), "malformed"))
        elif r < shares[0] + shares[1]:
            out.append((forged_controller_frame(rng), "controller"))
        else:
            out.append((forged_feedback_frame(rng), "feedback"))
    return out


def test_the_servo_bank_survives_a_flood_counts_every_frame_and_obeys_only_its_controller(open_bus):
    victim_bus, attacker = open_bus(), open_bus()
    frames = flood(random.Random(8), N, (0.4, 0.4))
    expected = {kind: sum(1 for _, k in frames if k == kind) for kind in ("malformed", "controller", "feedback")}
    bank = ServoBank(0.06, session_timeout_s=60.0)  # the orphan rule has its own test; here the controller lives
    rx = Receiver(victim_bus, bank.handle, "bank-rx")
    try:
        elbow, wheel = BY_NAME["r_elbow"].node_id, WHEEL_NODES[0]
        attacker.send(proto.encode_command(elbow, 1.25, 2.0, 0, session=S))  # the controller (same bus, for order)
        attacker.send(proto.encode_wheel_command(wheel, 0.5, 0, session=S))
        sent = 2
        tracemalloc.start()
        baseline = None
        t0 = time.monotonic()
        for i, (msg, _) in enumerate(frames):
            pace(i, t0)
            if i == N // 2:
                wait_for(lambda: bank.counters.frames == sent, 30, "the bank to take the first half")
                assert bank.nodes[elbow].target == pytest.approx(1.25, abs=1e-4)  # the controller's, not a forger's
                assert bank.nodes[wheel].target == pytest.approx(0.5, abs=1e-3)
                attacker.send(proto.encode_estop(True, 1, session=S))  # the controller latches half-way
                sent += 1
            attacker.send(msg)
            sent += 1
            if i == BASELINE_AT:
                wait_for(lambda: bank.counters.frames == sent, 30, "the bank to catch up")
                baseline = held_memory_b()
        wait_for(lambda: bank.counters.frames == sent, 60, f"the bank to take all {sent} frames")
        grown = held_memory_b() - baseline
        tracemalloc.stop()
    finally:
        rx.stop()
    c = bank.counters
    assert (c.rejected, c.refused, c.ignored) == (expected["malformed"], expected["controller"], expected["feedback"])
    assert sum(v for k, v in c.reasons.items() if "session" in k) == expected["controller"]
    assert rx.errors == 0
    # Nothing moved that should not: the controller's targets stand, the latch holds, the session is the controller's.
    assert bank.session == S and bank.estop and c.sessions_adopted == 1
    assert bank.nodes[elbow].target == pytest.approx(0.3)  # latched: holds where it is (the neutral pose here)
    assert all(n.target == pytest.approx(0.0) for n in bank.nodes.values() if n.wheel)  # latched: wheels stop
    assert all(n.commands == 0 for nid, n in bank.nodes.items() if nid not in (elbow, wheel))
    assert grown < MEMORY_SLACK_B, f"memory grew {grown} B over the flood: {grown_where()}"


def test_the_driver_survives_a_flood_counts_foreign_frames_and_latches_the_estop(open_bus, monkeypatch):
    # pytest keeps every log record of a test, arguments and all, for its report: on a loaded machine the
    # driver's rate-limited warnings over a longer flood held 75 KB there. That is the harness's memory,
    # not the driver's, so the motion loggers do not reach pytest's handler here (stderr still shows them).
    monkeypatch.setattr(logging.getLogger("motion_cpu"), "propagate", False)
    driver_bus, servo_bus, attacker = open_bus(), open_bus(), open_bus()
    frames = flood(random.Random(9), N, (0.3, 0.3))
    expected = {kind: sum(1 for _, k in frames if k == kind) for kind in ("malformed", "controller", "feedback")}
    cfg = load_config(environ={}).can
    host = FakeServoHost(servo_bus, cfg.watchdog_timeout_ms / 1000)
    events: list[tuple[str, dict]] = []
    driver = ServoDriver(driver_bus, cfg, lambda now: {"r_elbow": 1.0},
                         emit=lambda kind, **d: events.append((kind, d))).start()
    elbow = BY_NAME["r_elbow"].node_id
    try:
        # The flood starts once the driver commands every servo (whoever speaks first to a booted bank wins it).
        wait_for(lambda: host.bank.session == driver.session and not any(n.watchdog_hold for n in host.bank.nodes.values()),
                 10, "the driver to command every servo")
        t0 = time.monotonic()
        tracemalloc.start()
        baseline = held_elbow = None
        for i, (msg, _) in enumerate(frames):
            pace(i, t0)
            attacker.send(msg)
            if i % 100 == 0:
                drain(attacker)
            if i == BASELINE_AT:
                seen = sum(1 for _, k in frames[:i + 1] if k != "feedback")
                wait_for(lambda: driver.rejected_frames + sum(driver.foreign_frames.values()) >= seen, 30,
                         "the driver to catch up")
                baseline = held_memory_b()
                held_elbow = host.bank.nodes[elbow].target
        wait_for(lambda: driver.rejected_frames == expected["malformed"]
                 and sum(driver.foreign_frames.values()) == expected["controller"], 60, "the driver to count every frame")
        # What the driver sent and nobody has read yet is in flight, not held: the attacker's queue fills
        # with the driver's stream, and the servo side may lag on a loaded machine.
        wait_for(lambda: servo_bus.queue.qsize() < 100, 30, "the servo side to read what is queued for it")
        drain(attacker)
        grown = held_memory_b() - baseline
        tracemalloc.stop()
        elapsed_s = time.monotonic() - t0
        report = (host.bank.bus_report(), driver.bus_report(),
                  [(k, d.get("joints"), d.get("gap_ms"), d.get("count")) for k, d in events if k != "foreign_frame"])
        # Foreign commands on our IDs are an attack: the e-stop latched on every servo, and stays latched.
        assert driver.estop and driver.estop_source == "attack", report
        assert host.bank.estop and host.bank.session == driver.session, report
        assert host.bank.counters.sessions_adopted == 1, report
        # Latched, the servos hold: the elbow stays where the flood caught it.
        assert host.bank.nodes[elbow].target == pytest.approx(held_elbow, abs=0.01), report
        truth = host.bank.setpoints()[0]

        def off() -> dict[str, tuple]:
            """Joints whose measured pose is not the servo's, with what the driver knows of them."""
            h = driver.health
            return {j.name: (driver.measured()[j.name], truth[i], h[j.node_id].alive_flag, h[j.node_id].streaming)
                    for i, j in enumerate(JOINTS) if abs(driver.measured()[j.name] - truth[i]) >= 0.01}
        try:
            wait_for(lambda: not off(), 10, "the measured pose to be the servos' own")
        except AssertionError as err:
            raise AssertionError(f"{err}: {off()} {report}") from None
        assert driver.forged_states > 0
        # At most one event per kind per second, over the time the events were collected: the wait above for the
        # measured pose goes on after the flood, and its events count too (bounded by the flood's time alone, one
        # more in that wait failed the check by 0.01 s once).
        seen, collected_s = list(events), time.monotonic() - t0
        kinds = {k for k, _ in seen}
        assert {"foreign_frame", "forged_state"} <= kinds
        for kind in kinds:
            assert sum(1 for k, _ in seen if k == kind) <= collected_s + 2, (kind, collected_s)
        assert grown < MEMORY_SLACK_B, f"memory grew {grown} B over the flood: {grown_where()}"
    finally:
        driver.close()
        host.close()
