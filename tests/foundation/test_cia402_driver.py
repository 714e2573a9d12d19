"""The servo driver on CiA 402 drives (``can.protocol = cia402``): bring-up, limits, e-stop, attack, faults, reboot.

The motion process's ``ServoDriver`` and the sim's ``Cia402DriveBank`` back to back on python-can's
virtual bus; a listener records every frame, so the checks read the bus, not the driver's word.
"""
from __future__ import annotations

import itertools
import struct
import time

import can
import pytest

from common.can.cia402 import master as master_module
from common.can.cia402 import objects as ob
from common.can.cia402.states import CW_FAULT_RESET, State, decode_statusword
from common.config import load_config
from common.joints import BY_NAME, JOINTS
from helpers import wait_for
from motion_cpu.actuation.servo_driver import ServoDriver
from test_cia402 import DriveHost, Listener

ELBOW = BY_NAME["r_elbow"]
ENABLE_OPERATION = 0x0F
_channels = itertools.count()


class Rig:
    """Driver (motion) and drive bank (sim) on one virtual channel, with a listener; drives start on demand."""

    def __init__(self, start_drives: bool = True) -> None:
        channel = f"cia402-driver-{next(_channels)}"
        self.cfg = load_config(environ={}, overrides=["can.protocol=cia402", "can.interface=virtual",
                                                      f"can.channel={channel}"])
        self.buses = [can.Bus(interface="virtual", channel=channel) for _ in range(3)]
        self.listener = Listener(self.buses[2])
        self.events: list[tuple[str, dict]] = []
        self.wanted: dict[str, float] = {}
        self.driver = ServoDriver(self.buses[0], self.cfg.can, lambda now: dict(self.wanted),
                                  emit=lambda kind, **d: self.events.append((kind, d)), cia402=self.cfg.cia402)
        self.driver.start()
        self.host: DriveHost | None = None
        if start_drives:
            self.start_drives()

    def start_drives(self) -> DriveHost:
        self.host = DriveHost(self.buses[1], self.cfg.cia402)
        return self.host

    def drive_states(self) -> dict[str, str | None]:
        return {n: j.get("drive_state") for n, j in self.driver.joints_report(time.monotonic()).items()}

    def wait_enabled(self, timeout_s: float = 15.0) -> None:
        wait_for(lambda: all(s == State.OPERATION_ENABLED.value for s in self.drive_states().values()), timeout_s,
                 "every drive in Operation Enabled")

    def rpdos(self, node_id: int, since_s: float = 0.0) -> list[tuple[float, int, float]]:
        """(arrival, controlword, target rad) of each RPDO1 to ``node_id`` on the bus."""
        counts = self.cfg.cia402.counts_per_rad_of(JOINTS[node_id - 1].name)
        return [(t, *struct.unpack_from("<H", m.data), struct.unpack_from("<i", m.data, 2)[0] / counts)
                for t, m in list(self.listener.frames)
                if t >= since_s and m.arbitration_id == ob.RPDO1_BASE + node_id and len(m.data) == 6]

    def close(self) -> None:
        self.driver.close()
        if self.host is not None:
            self.host.close()
        self.listener.rx.stop()
        for bus in self.buses:
            bus.shutdown()


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def test_drives_that_start_after_the_driver_are_set_up_enabled_and_follow_the_source(monkeypatch):
    # A silent drive is probed only every BRING_UP_PROBE_S; one heard (its boot-up) is set up at once,
    # so with the probe a minute away the drives still come up within the wait below.
    monkeypatch.setattr(master_module, "BRING_UP_PROBE_S", 60.0)
    r = Rig(start_drives=False)
    try:
        time.sleep(2 * r.cfg.cia402.sdo_timeout_s + 0.3)  # motion first, the sim later: the first probes go unanswered
        assert all(s is None for s in r.drive_states().values())
        r.start_drives()
        r.wait_enabled()
        r.wanted["r_elbow"] = 1.2
        wait_for(lambda: abs((r.driver.measured()["r_elbow"] or 0.0) - 1.2) < 0.01, 10, "the elbow at 1.2 rad")
        assert r.driver.bus_report()["protocol"] == "cia402"
    finally:
        r.close()


def test_every_commanded_target_keeps_the_joints_velocity_and_acceleration_limits(rig):
    rig.wait_enabled()
    t0 = time.monotonic()
    for goal in (2.2, 0.1, 1.5):  # full-speed moves, reversed mid-way, and an e-stop in the middle of one
        rig.wanted["r_elbow"] = goal
        time.sleep(0.35)
    rig.driver.engage_estop()
    time.sleep(0.3)
    assert rig.driver.release_estop()[0]
    rig.wanted["r_elbow"] = 0.4
    wait_for(lambda: abs((rig.driver.measured()["r_elbow"] or 0.0) - 0.4) < 0.01, 10, "the elbow at 0.4 rad")
    assert_elbow_stream_within_limits(rig, t0)


def assert_elbow_stream_within_limits(rig: Rig, t0: float) -> None:
    """The elbow's RPDO targets since ``t0`` step no faster, and change step no faster, than the joint may."""
    period = 1.0 / rig.cfg.can.command_rate_hz
    count = 1.0 / rig.cfg.cia402.counts_per_rad_of("r_elbow")
    pause_s = rig.cfg.can.watchdog_timeout_ms / 1000.0
    # A drive follows its target only in Operation Enabled: the RPDOs count while the elbow's last TPDO1
    # (in arrival order on the same bus) said so, and a quick stop, a master-lost stop or a pause of the
    # stream longer than the watchdog (the driver restarts at rest: stream_paused) restarts the count.
    steps, accels, prev, state, last_t = [], [], None, None, None
    for t, m in list(rig.listener.frames):
        if t < t0:
            continue
        if m.arbitration_id == ob.TPDO1_BASE + ELBOW.node_id and len(m.data) == 6:
            state = decode_statusword(struct.unpack_from("<H", m.data)[0])
            if state is not State.OPERATION_ENABLED:
                prev = None
            continue
        if m.arbitration_id != ob.RPDO1_BASE + ELBOW.node_id or len(m.data) != 6:
            continue
        cw, counts = struct.unpack_from("<Hi", m.data)
        paused, last_t = last_t is not None and t - last_t > pause_s, t
        if cw != ENABLE_OPERATION or state is not State.OPERATION_ENABLED or paused:
            prev = None
            if cw != ENABLE_OPERATION or state is not State.OPERATION_ENABLED:
                continue
        x = counts * count
        if prev is not None:
            steps.append(x - prev[0])
            if prev[1] is not None:
                accels.append((x - prev[0]) - prev[1])
        prev = (x, None if prev is None else x - prev[0])
    assert len(steps) > 100 and max(abs(s) for s in steps) > 0.5 * ELBOW.max_velocity_rad_s * period  # it moved
    assert max(abs(s) for s in steps) <= ELBOW.max_velocity_rad_s * period + 2 * count
    assert max(abs(a) for a in accels) <= ELBOW.max_acceleration_rad_s2 * period ** 2 + 4 * count


def test_estop_quick_stops_every_drive_and_release_restarts_from_the_measured_pose(rig):
    rig.wait_enabled()
    rig.wanted["r_elbow"] = 2.0
    time.sleep(0.3)
    rig.driver.engage_estop()
    engaged = time.monotonic()
    wait_for(lambda: all(s is State.QUICK_STOP_ACTIVE for s in rig.host.bank.states().values()), 5,
             "every drive in Quick Stop Active")
    late = [cw for _, cw, _ in rig.rpdos(ELBOW.node_id, engaged + 0.05) if cw == ENABLE_OPERATION]
    assert late == [], "an enable-operation controlword went out under the e-stop"
    wait_for(lambda: set(rig.drive_states().values()) == {State.QUICK_STOP_ACTIVE.value}, 5,
             "the driver's report of every drive in Quick Stop Active")
    time.sleep(0.5)  # the quick stop has ramped the elbow to rest
    stopped_at = rig.host.bank.setpoints()[0][JOINTS.index(ELBOW)]
    released = time.monotonic()
    assert rig.driver.release_estop() == (True, "released")
    rig.wait_enabled(5)
    first = next(x for _, cw, x in rig.rpdos(ELBOW.node_id, released) if cw == ENABLE_OPERATION)
    assert abs(first - stopped_at) < 0.01, f"the first target after the release is {first}, the elbow at {stopped_at}"
    wait_for(lambda: abs((rig.driver.measured()["r_elbow"] or 0.0) - 2.0) < 0.01, 10, "the elbow on to 2.0 rad")


def test_a_foreign_rpdo_on_a_drives_id_latches_the_estop_as_an_attack(rig):
    rig.wait_enabled()
    forged = can.Message(arbitration_id=ob.RPDO1_BASE + ELBOW.node_id, is_extended_id=False,
                         data=struct.pack("<Hi", ENABLE_OPERATION, 0))
    rig.buses[2].send(forged)
    wait_for(lambda: rig.driver.estop, 5, "the e-stop latched")
    assert rig.driver.estop_source == "attack"
    assert rig.driver.bus_report()["foreign_frames"].get("RPDO1") == 1
    wait_for(lambda: all(s is State.QUICK_STOP_ACTIVE for s in rig.host.bank.states().values()), 5,
             "every drive in Quick Stop Active")
    ok, why = rig.driver.release_estop()
    assert not ok and "foreign" in why  # refused while the attack is recent


def test_a_drive_fault_is_an_event_and_a_safe_hold_and_it_stays_down_until_the_release(rig):
    rig.wait_enabled()
    rig.host.bank.inject_fault("r_elbow")
    wait_for(lambda: any(k == "emcy" and d["code"] == f"0x{ob.EMCY_DEVICE_HARDWARE:04X}" for k, d in rig.events), 5,
             "the EMCY event")
    assert rig.driver.safe_hold and "EMCY 0x5000" in rig.driver.hold_reason
    wait_for(lambda: rig.drive_states()["r_elbow"] == State.FAULT.value, 5, "the elbow in Fault")
    time.sleep(0.3)
    assert rig.host.bank.state("r_elbow") is State.FAULT  # never reset behind the operator's back
    assert rig.driver.joints_report(time.monotonic())["r_elbow"]["last_emcy"] == "0x5000"
    rig.driver.engage_estop()
    t = time.monotonic()
    assert rig.driver.release_estop()[0]
    rig.wait_enabled(5)
    assert any(cw & CW_FAULT_RESET for _, cw, _ in rig.rpdos(ELBOW.node_id, t))


def test_a_rebooted_drive_bank_is_set_up_again(rig):
    rig.wait_enabled()
    rig.host.close()  # the sim stops ...
    wait_for(lambda: all(s != State.OPERATION_ENABLED.value for s in rig.drive_states().values())
             or rig.driver.bus_report()["lost"], 5, "the drives lost")
    rig.start_drives()  # ... and starts again: drives boot with their EDS defaults
    rig.wait_enabled()
    rig.wanted["r_elbow"] = 0.9
    wait_for(lambda: abs((rig.driver.measured()["r_elbow"] or 0.0) - 0.9) < 0.01, 10, "the elbow at 0.9 rad")
    statuswords = [struct.unpack_from("<H", m.data)[0] for _, m in list(rig.listener.frames)
                   if m.arbitration_id == ob.TPDO1_BASE + ELBOW.node_id and len(m.data) == 6]
    assert decode_statusword(statuswords[-1]) is State.OPERATION_ENABLED


def test_a_forged_tpdo_that_jumps_is_refused_and_holds_the_arm_safe(rig):
    rig.wait_enabled()
    before = rig.driver.measured()["r_elbow"]
    counts = rig.cfg.cia402.counts_per_rad_of("r_elbow")
    forged = can.Message(arbitration_id=ob.TPDO1_BASE + ELBOW.node_id, is_extended_id=False,
                         data=struct.pack("<Hi", 0x0637, round((before + 1.0) * counts)))  # Operation Enabled, +1 rad
    rig.buses[2].send(forged)
    wait_for(lambda: any(k == "forged_state" and d["joints"] == ["r_elbow"] for k, d in rig.events), 5,
             "the forged_state event")
    assert rig.driver.safe_hold and "TPDO1" in rig.driver.hold_reason
    assert abs(rig.driver.measured()["r_elbow"] - before) < 0.05  # the forged position was never taken
    assert rig.driver.bus_report()["cia402"]["implausible"] >= 1
