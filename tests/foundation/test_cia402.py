"""CiA 402 drives: the state machine, the sim's drives and the master, on each bus backend.

The pure parts (state machine, set-point limits, config) run without a bus; the drives alone
are driven frame by frame on the drives' own clock; master and drives back to back run on
python-can's ``virtual`` bus and again through the python-can-remote bridge.
"""
from __future__ import annotations

import random
import struct
import threading
import time
from collections import deque

import can
import numpy as np
import pytest

from common.can.bridge import Bridge
from common.can.bus import open_bus
from common.can.cia402 import Cia402Error
from common.can.cia402 import objects as ob
from common.can.cia402.master import Cia402Master, EmcyEvent
from common.can.cia402.states import (TRANSITIONS, Command, Event, State, command_toward, controlword,
                                      decode_controlword, decode_statusword, next_transition, path, statusword)
from common.can.io import Receiver
from common.config import load_config
from common.config.cia402 import Cia402Config
from common.errors import ConfigError
from common.joints import BY_NAME, JOINTS, NEUTRAL_POSE_RAD
from helpers import free_port, wait_for
from sim.cia402_drive import Cia402DriveBank
from sim.cia402_joint import follow, ramp_down

ELBOW = BY_NAME["r_elbow"]
ELBOW_INDEX = [j.name for j in JOINTS].index("r_elbow")
#: The drives' consumer time in the bus tests: long (a loaded machine's stall is no loss), yet a tick after it is < 100 ms.
CONSUMER_MS = 90


# --- the state machine, pure ----------------------------------------------------------------------
class TestStateMachine:
    def test_every_state_round_trips_through_its_statusword(self):
        for state in State:
            assert decode_statusword(statusword(state)) is state
            assert decode_statusword(statusword(state, target_reached=True, internal_limit=True)) is state

    def test_a_statusword_matching_no_state_is_refused_with_its_bits(self):
        with pytest.raises(ValueError, match="0x0001 matches no CiA 402 state"):
            decode_statusword(0x0001)
        with pytest.raises(ValueError, match="not a 16-bit"):
            decode_statusword(0x10000)

    def test_controlwords_decode_to_their_commands_and_fault_reset_is_an_edge(self):
        for command in Command:
            assert decode_controlword(controlword(command), previous=0) is command
        assert decode_controlword(0x80, previous=0x80) is None  # held high: no second reset
        assert decode_controlword(0x0F | 0x80, previous=0x0F) is Command.FAULT_RESET
        with pytest.raises(ValueError, match="controlword -1"):
            decode_controlword(-1, 0)

    def test_every_transition_is_taken_by_each_of_its_triggers(self):
        for t in TRANSITIONS:
            sources = [t.source] if t.source is not None else \
                [s for s in State if s not in (State.FAULT, State.FAULT_REACTION_ACTIVE)]
            for source in sources:
                for trigger in t.trigger:
                    taken = next_transition(source, trigger)
                    assert taken is not None and taken.target is t.target, (t.number, source, trigger)
        assert next_transition(State.FAULT, Event.FAULT) is None  # a fault does not re-enter its reaction
        assert next_transition(State.SWITCH_ON_DISABLED, Command.ENABLE_OPERATION) is None  # no shortcut

    def test_the_masters_paths(self):
        assert path(State.SWITCH_ON_DISABLED, State.OPERATION_ENABLED) == [2, 3, 4]
        assert path(State.FAULT, State.OPERATION_ENABLED) == [15, 2, 3, 4]
        assert path(State.QUICK_STOP_ACTIVE, State.OPERATION_ENABLED) == [16]
        assert path(State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE) == [11]
        assert path(State.SWITCHED_ON, State.QUICK_STOP_ACTIVE) == [10]  # never enabled on the way to a stop
        assert command_toward(State.FAULT_REACTION_ACTIVE, State.OPERATION_ENABLED) is None
        with pytest.raises(ValueError, match="goal 'Fault'"):
            command_toward(State.FAULT, State.FAULT)


def test_setpoint_generator_keeps_velocity_and_acceleration_limits():
    rng = random.Random(4)
    vmax, amax, dt = ELBOW.max_velocity_rad_s, ELBOW.max_acceleration_rad_s2, 1 / 240
    p, v, target = 0.3, 0.0, 0.3
    for step in range(6000):
        if step % 97 == 0:
            target = rng.uniform(ELBOW.lower_rad, ELBOW.upper_rad)  # a new goal anywhere, any time
        if step % 1500 == 1400:
            for _ in range(300):  # a quick stop in the middle of a move
                p2, v2 = ramp_down(p, v, amax, dt)
                assert abs(v2 - v) <= amax * dt + 1e-9 and abs(p2 - p) <= vmax * dt + 1e-9
                p, v = p2, v2
            assert v == 0.0
        p2, v2 = follow(p, v, target, vmax, amax, dt)
        assert abs(v2) <= vmax + 1e-9 and abs(v2 - v) <= amax * dt + 1e-9, step
        assert abs(p2 - p) <= vmax * dt + 1e-9, step
        p, v = p2, v2


def test_config_defaults_are_valid_and_bad_values_say_what_is_wrong():
    cfg = Cia402Config()
    assert len(cfg.counts_per_rad) == len(JOINTS) and cfg.consumer_heartbeat_ms <= 100
    cases = [
        (dict(counts_per_rad=[1000.0] * 3), "must be a list of 12 numbers"),
        (dict(consumer_heartbeat_ms=150), "consumer_heartbeat_ms = 150: must be <= 100"),
        (dict(master_node_id=6), "is a joint drive's node ID"),
        (dict(master_heartbeat_ms=40, consumer_heartbeat_ms=60), "at least twice master_heartbeat_ms"),
        (dict(counts_per_rad=[1e9] * 12), "beyond INTEGER32"),
        (dict(counts_per_rad=[0.0] * 12), r"counts_per_rad \(head_pan\) = 0.0: must be > 0.0"),
    ]
    for kwargs, message in cases:
        with pytest.raises(ConfigError, match=message):
            Cia402Config(**kwargs)


# --- the sim's drives alone, frame by frame on the drives' clock ---------------------------------
def rpdo(node_id: int, cw: int, target: int = 0) -> can.Message:
    return can.Message(arbitration_id=ob.RPDO1_BASE + node_id, data=struct.pack("<Hi", cw, target), is_extended_id=False)


def sdo_write(node_id: int, index: int, value: int) -> can.Message:
    """An expedited SDO download of one byte (CiA 301 "initiate download", e = s = 1, n = 3)."""
    return can.Message(arbitration_id=ob.SDO_RX_BASE + node_id, data=struct.pack("<BHBB3x", 0x2F, index, 0, value & 0xFF),
                       is_extended_id=False)


SYNC = can.Message(arbitration_id=ob.SYNC_ID, data=b"", is_extended_id=False)


def test_a_drive_takes_every_commanded_transition():
    bus = can.Bus(interface="virtual", channel="cia402-drive-alone")
    try:
        bank = Cia402DriveBank(bus, now_s=0.0)
        n = ELBOW.node_id
        bank.handle(can.Message(arbitration_id=0, data=[0x01, n], is_extended_id=False), 0.0)  # NMT start
        t = [0.0]

        def command(cw: int) -> State:
            t[0] += 0.01
            bank.handle(rpdo(n, cw, ob.to_counts(0.3, bank.by_name["r_elbow"].counts_per_rad)), t[0])
            bank.handle(SYNC, t[0])
            return bank.state("r_elbow")

        sd = bank.by_name["r_elbow"]
        bank.handle(sdo_write(n, ob.MODES_OF_OPERATION, ob.MODE_CSP), 0.0)
        assert sd.mode == ob.MODE_CSP
        cw = {c: controlword(c) for c in Command}
        for sequence in ([cw[Command.SHUTDOWN], cw[Command.SWITCH_ON], cw[Command.SHUTDOWN],   # 2 3 6
                          cw[Command.DISABLE_VOLTAGE]],                                      # 7
                         [cw[Command.SHUTDOWN], cw[Command.SWITCH_ON], cw[Command.ENABLE_OPERATION],  # 2 3 4
                          cw[Command.SWITCH_ON], cw[Command.ENABLE_OPERATION], cw[Command.SHUTDOWN],  # 5 4 8
                          cw[Command.SWITCH_ON], cw[Command.DISABLE_VOLTAGE]],               # 3 10
                         [cw[Command.SHUTDOWN], cw[Command.SWITCH_ON], cw[Command.ENABLE_OPERATION],
                          cw[Command.DISABLE_VOLTAGE]],                                      # 2 3 4 9
                         [cw[Command.SHUTDOWN], cw[Command.SWITCH_ON], cw[Command.ENABLE_OPERATION],
                          cw[Command.QUICK_STOP], cw[Command.DISABLE_VOLTAGE]]):             # 2 3 4 11 12
            for word in sequence:
                command(word)
            assert bank.state("r_elbow") is State.SWITCH_ON_DISABLED
        assert sd.transitions == [0, 1, 2, 3, 6, 7, 2, 3, 4, 5, 4, 8, 3, 10, 2, 3, 4, 9, 2, 3, 4, 11, 12]
        # Without op mode 8 the drive does not enable: it stays Switched On.
        bank.handle(sdo_write(n, ob.MODES_OF_OPERATION, 0), t[0])
        bank.handle(sdo_write(n, ob.MODES_OF_OPERATION, 1), t[0])  # profile position: refused (SDO abort)
        assert sd.mode == 0
        assert [command(w) for w in (cw[Command.SHUTDOWN], cw[Command.SWITCH_ON], cw[Command.ENABLE_OPERATION])] \
            == [State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.SWITCHED_ON]
        # A fault from a tick: 13, then 14 once the ramp is done; reset by an edge of bit 7 (15).
        bank.inject_fault("r_elbow")
        bank.tick(t[0] + 0.01, bank.setpoints()[0])
        bank.tick(t[0] + 0.02, bank.setpoints()[0])
        assert sd.transitions[-2:] == [13, 14] and sd.error_code == ob.EMCY_DEVICE_HARDWARE
        assert command(controlword(Command.FAULT_RESET)) is State.SWITCH_ON_DISABLED
        assert sd.transitions[-1] == 15 and sd.error_code == 0
        # Taken out of NMT Operational while enabled (a master restarting): a lost master, so a quick stop (11).
        bank.handle(sdo_write(n, ob.MODES_OF_OPERATION, ob.MODE_CSP), t[0])
        for w in (cw[Command.SHUTDOWN], cw[Command.SWITCH_ON], cw[Command.ENABLE_OPERATION]):
            command(w)
        bank.handle(can.Message(arbitration_id=0, data=[0x80, 0], is_extended_id=False), t[0])  # all: pre-op
        assert sd.transitions[-4:] == [2, 3, 4, 11] and sd.node.nmt.state == "PRE-OPERATIONAL"
        bank.close()
    finally:
        bus.shutdown()


def test_a_quick_stopped_drive_ramps_down_and_reenables_only_at_rest():
    bus = can.Bus(interface="virtual", channel="cia402-drive-ramp")
    try:
        bank = Cia402DriveBank(bus, now_s=0.0)
        n, d = ELBOW.node_id, bank.by_name["r_elbow"]
        bank.handle(can.Message(arbitration_id=0, data=[0x01, n], is_extended_id=False), 0.0)
        bank.handle(sdo_write(n, ob.MODES_OF_OPERATION, ob.MODE_CSP), 0.0)
        goal = ob.to_counts(2.0, d.counts_per_rad)
        t = 0.0
        for word in (0x06, 0x07, 0x0F, 0x0F):
            t += 0.01
            bank.handle(rpdo(n, word, goal), t)
            bank.handle(SYNC, t)
        for _ in range(40):  # 0.2 s on the drives' clock: the elbow speeds up toward 2.0 rad
            t += 0.005
            bank.tick(t, bank.setpoints()[0])
        moving = d.velocity_rad_s
        assert moving > 1.0 and bank.state("r_elbow") is State.OPERATION_ENABLED
        bank.handle(rpdo(n, 0x02, goal), t)  # quick stop
        bank.handle(SYNC, t)
        t += 0.005
        bank.tick(t, bank.setpoints()[0])
        bank.handle(rpdo(n, 0x0F, goal), t)  # enable operation while the ramp still runs: not yet
        bank.handle(SYNC, t)
        assert bank.state("r_elbow") is State.QUICK_STOP_ACTIVE and 0 < d.velocity_rad_s < moving
        while d.velocity_rad_s > 0:
            t += 0.005
            bank.tick(t, bank.setpoints()[0])
        held = d.position_rad
        bank.handle(SYNC, t)  # the enable is still in the RPDO: taken now, at rest, from where the ramp ended
        assert bank.state("r_elbow") is State.OPERATION_ENABLED and d.transitions[-2:] == [11, 16]
        assert d.position_rad == held and d.velocity_rad_s == 0.0
        bank.close()
    finally:
        bus.shutdown()


# --- master and drives back to back ---------------------------------------------------------------
class DriveHost:
    """Runs a Cia402DriveBank like the sim does: a Receiver feeds it, a loop ticks it with positions at the set-points."""

    def __init__(self, bus: can.BusABC, cfg: Cia402Config, joints=JOINTS) -> None:
        self.bus = bus
        counts = [cfg.counts_per_rad_of(j.name) for j in joints]
        self.bank = Cia402DriveBank(bus, counts, joints=joints, now_s=time.monotonic())
        self.elbow = [j.name for j in joints].index("r_elbow")
        self.positions = self.bank.setpoints()[0]
        #: (drive time, elbow set-point, elbow state) per tick.
        self.samples: deque[tuple[float, float, State]] = deque(maxlen=20000)
        self.rx = Receiver(bus, self.bank.handle, "drive-rx")
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._loop, name="drive-tick", daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while not self._stop.wait(0.004):
            now = time.monotonic()
            self.bank.tick(now, self.positions)
            self.positions = self.bank.setpoints()[0]
            self.samples.append((now, float(self.positions[self.elbow]), self.bank.state("r_elbow")))

    def pause(self) -> None:
        """Stop ticking: from now on the test runs the drives' clock by hand."""
        self._stop.set()
        self.thread.join(2)

    def close(self) -> None:
        self.pause()
        self.rx.stop()
        self.bank.close()


class Listener:
    """Every frame on the bus, with its arrival time."""

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus
        self.frames: deque[tuple[float, can.Message]] = deque(maxlen=200000)
        self.rx = Receiver(bus, lambda m, now: self.frames.append((now, m)), "listener-rx")

    def emcys(self, code: int) -> set[int]:
        """Node IDs that sent an EMCY with this error code."""
        return {m.arbitration_id - ob.EMCY_BASE for _, m in list(self.frames)
                if ob.EMCY_BASE < m.arbitration_id <= ob.EMCY_BASE + 0x7F and len(m.data) == 8
                and struct.unpack_from("<H", m.data)[0] == code}


class Rig:
    def __init__(self, buses: tuple[can.BusABC, can.BusABC, can.BusABC], cfg: Cia402Config) -> None:
        self.master_bus, self.drive_bus, self.listen_bus = buses
        self.cfg = cfg
        self.listener = Listener(self.listen_bus)
        self.host = DriveHost(self.drive_bus, cfg)
        self.emcys: list[EmcyEvent] = []
        self.master = self.new_master()

    def new_master(self) -> Cia402Master:
        return Cia402Master(self.master_bus, self.cfg, on_emcy=self.emcys.append)

    def close(self) -> None:
        self.master.close()
        self.host.close()
        self.listener.rx.stop()
        for bus in (self.master_bus, self.drive_bus, self.listen_bus):
            bus.shutdown()


def all_in(states: dict, state: State) -> bool:
    return all(s is state for s in states.values())


class TestCia402Virtual:
    """Master and sim drives back to back on python-can's in-process virtual bus."""

    def open_buses(self, request) -> tuple[can.BusABC, can.BusABC, can.BusABC]:
        channel = f"cia402-{request.node.name}"
        return tuple(can.Bus(interface="virtual", channel=channel) for _ in range(3))

    def rig_config(self) -> Cia402Config:
        return Cia402Config(consumer_heartbeat_ms=CONSUMER_MS, sdo_timeout_s=2.0)  # a loaded 2-core machine

    @pytest.fixture
    def rig(self, request):
        rig = Rig(self.open_buses(request), self.rig_config())
        try:
            rig.master.start()
            yield rig
        finally:
            rig.close()

    def test_startup_reaches_operation_enabled(self, rig):
        bank, master = rig.host.bank, rig.master
        assert all_in(master.states(), State.OPERATION_ENABLED)
        for d in bank.drives:
            assert d.transitions == [0, 1, 2, 3, 4], d.joint.name
            assert d.node.nmt.state == "OPERATIONAL" and d.mode == ob.MODE_CSP
            assert d.master_id == rig.cfg.master_node_id and d.consumer_s == CONSUMER_MS / 1000
        measured = master.measured()
        for j in JOINTS:
            assert measured[j.name] == pytest.approx(NEUTRAL_POSE_RAD[j.name], abs=1e-4)
        assert master.report()["rejected"] == 0 and bank.bus_report()["rejected"] == 0

    def test_targets_move_the_joints_within_their_limits(self, rig):
        master = rig.master
        wanted = {"r_elbow": 1.5, "head_pan": 9.0, "l_elbow": float("nan"), "nose": 1.0}

        def stream():
            master.set_targets(wanted)
            return abs(master.measured()["r_elbow"] - 1.5) < 1e-3 and \
                abs(master.measured()["head_pan"] - BY_NAME["head_pan"].upper_rad) < 1e-3
        wait_for(stream, 10, "r_elbow at 1.5 rad and head_pan at its limit")
        assert master.rejected_targets >= 2  # NaN and the unknown joint
        assert master.measured()["l_elbow"] == pytest.approx(NEUTRAL_POSE_RAD["l_elbow"], abs=1e-4)
        assert master.velocities()["r_elbow"] is not None

    def test_estop_quick_stops_and_release_reenables_without_a_jump(self, rig):
        master, host = rig.master, rig.host
        t_move = time.monotonic()
        wait_for(lambda: master.set_targets({"r_elbow": ELBOW.upper_rad}) and
                 master.measured()["r_elbow"] > 1.0, 10, "the elbow moving up")
        master.quick_stop()
        wait_for(lambda: all_in(host.bank.states(), State.QUICK_STOP_ACTIVE), 5, "every drive in Quick Stop Active")
        one_count = 1.0 / rig.cfg.counts_per_rad_of("r_elbow")
        wait_for(lambda: host.bank.by_name["r_elbow"].velocity_rad_s == 0.0, 5, "the elbow's set-point at rest")
        held = host.bank.setpoints()[0][ELBOW_INDEX]
        wait_for(lambda: abs(master.measured()["r_elbow"] - held) <= one_count, 5, "the measured elbow there too")
        assert held < ELBOW.upper_rad - 0.05  # it stopped on the way, not at the goal
        # The ramp down kept the joint's acceleration limit (second differences of the set-points).
        stop = [(t, p) for t, p, s in list(host.samples) if t > t_move and s is State.QUICK_STOP_ACTIVE]
        for (t0, p0), (t1, p1), (t2, p2) in zip(stop, stop[1:], stop[2:]):
            accel = ((p2 - p1) / (t2 - t1) - (p1 - p0) / (t1 - t0)) / ((t2 - t0) / 2)
            assert abs(accel) <= ELBOW.max_acceleration_rad_s2 * 1.01 + 1e-6
        assert master.set_targets({"r_elbow": 0.5}) == 0  # stopped drives take no targets
        t_release = time.monotonic()
        master.release()
        master.wait_states(State.OPERATION_ENABLED, 5)
        for d in host.bank.drives:
            assert d.transitions[-2:] == [11, 16], d.joint.name
        # The first enabling RPDO carried the measured position as its target: the joint did not move.
        def enabling():  # the listener's copy of the first enabling RPDO of the elbow (its thread may lag)
            frames = list(rig.listener.frames)
            found = [i for i, (t, m) in enumerate(frames) if t >= t_release
                     and m.arbitration_id == ob.RPDO1_BASE + ELBOW.node_id
                     and struct.unpack_from("<H", m.data)[0] == controlword(Command.ENABLE_OPERATION)]
            return (frames, found[0]) if found else None
        frames, first = wait_for(enabling, 5, "the listener to see the enabling RPDO")
        actual = [m for _, m in frames[:first] if m.arbitration_id == ob.TPDO1_BASE + ELBOW.node_id]
        assert actual, "no TPDO1 of the elbow before its enable"
        target = struct.unpack_from("<i", frames[first][1].data, 2)[0]
        assert abs(target - struct.unpack_from("<i", actual[-1].data, 2)[0]) <= 1
        d = host.bank.by_name["r_elbow"]
        detail = f"held {held}, enable target {target * one_count}, set-point {d.position_rad}, {list(d.transitions)}"
        assert target * one_count == pytest.approx(held, abs=one_count), detail
        assert d.position_rad == pytest.approx(held, abs=one_count), detail

    def test_fault_and_fault_reset(self, rig):
        master, bank = rig.master, rig.host.bank
        bank.inject_fault("r_elbow")
        wait_for(lambda: master.states()["r_elbow"] is State.FAULT, 5, "the master to see the elbow's fault")
        wait_for(lambda: any(e.node_id == ELBOW.node_id and e.code == ob.EMCY_DEVICE_HARDWARE for e in rig.emcys),
                 5, "the EMCY 0x5000 callback")
        event = next(e for e in rig.emcys if e.code == ob.EMCY_DEVICE_HARDWARE)
        assert event.joint == "r_elbow" and event.register & ob.ERR_GENERIC
        assert all(s is State.OPERATION_ENABLED for n, s in master.states().items() if n != "r_elbow")
        # No release, no reset: the fault stays while the master runs.
        cycles = master.cycles
        wait_for(lambda: master.cycles > cycles + 10, 5, "ten more command cycles")
        assert bank.state("r_elbow") is State.FAULT
        master.release()
        master.wait_states(State.OPERATION_ENABLED, 5)
        assert bank.by_name["r_elbow"].transitions[-6:] == [13, 14, 15, 2, 3, 4]
        wait_for(lambda: any(e.node_id == ELBOW.node_id and e.code == 0 for e in rig.emcys), 5, "the EMCY reset")

    def test_master_lost_quick_stops_and_sends_emcy_8130(self, rig):
        master, bank = rig.master, rig.host.bank
        master.close(quick_stop=False)  # falls silent, like a crashed master
        wait_for(lambda: all_in(bank.states(), State.QUICK_STOP_ACTIVE), 5, "every drive to quick-stop on its own")
        wait_for(lambda: rig.listener.emcys(ob.EMCY_HEARTBEAT_LOST) == {j.node_id for j in JOINTS}, 5,
                 "EMCY 0x8130 from every drive")
        for d in bank.drives:
            assert d.transitions[-1] == 11 and d.master_lost and d.error_register & ob.ERR_COMMUNICATION
        # A restarted master takes the drives over from Quick Stop Active (transition 16), where they are.
        held = bank.setpoints()[0].copy()
        rig.master = rig.new_master().start()
        assert all(d.transitions[-1] == 16 for d in bank.drives)
        assert np.allclose(bank.setpoints()[0], held, atol=1.0 / min(rig.cfg.counts_per_rad))  # within a count
        wait_for(lambda: {e.node_id for e in rig.emcys if e.code == 0} == {j.node_id for j in JOINTS}, 5,
                 "an EMCY reset from every drive")

    def test_master_lost_within_the_consumer_time_on_the_drives_clock(self, rig):
        bank = rig.host.bank
        rig.host.pause()  # the test runs the drives' clock from here
        rig.master.close(quick_stop=False)
        ignored = bank.counters.ignored
        rig.master_bus.send(can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False))  # behind the last beat
        wait_for(lambda: bank.counters.ignored > ignored, 5, "the drives to have every frame of the master")
        seen = {d.master_seen_s for d in bank.drives}
        assert len(seen) == 1 and None not in seen
        t_beat = seen.pop()
        positions = bank.setpoints()[0]
        consumer_s = CONSUMER_MS / 1000
        bank.tick(t_beat + consumer_s - 0.001, positions)
        assert all_in(bank.states(), State.OPERATION_ENABLED)
        bank.tick(t_beat + consumer_s + 0.001, positions)
        assert all_in(bank.states(), State.QUICK_STOP_ACTIVE)
        assert all(d.lost_after_s <= 0.100 for d in bank.drives)
        wait_for(lambda: rig.listener.emcys(ob.EMCY_HEARTBEAT_LOST) == {j.node_id for j in JOINTS}, 5,
                 "EMCY 0x8130 from every drive")
        bank.tick(t_beat + 1.0, positions)
        assert np.allclose(bank.setpoints()[0], positions)  # holding

    def test_malformed_frames_are_refused_and_the_chain_keeps_running(self, rig):
        master, bank, tx = rig.master, rig.host.bank, rig.listen_bus
        n = ELBOW.node_id
        bad = [
            can.Message(arbitration_id=ob.RPDO1_BASE + n, data=b"\x0f\x00\x00", is_extended_id=False),
            can.Message(arbitration_id=ob.NMT_ID, data=b"\x01", is_extended_id=False),
            can.Message(arbitration_id=ob.NMT_ID, data=b"\x33\x00", is_extended_id=False),
            can.Message(arbitration_id=ob.SDO_RX_BASE + n, data=b"\x40\x00\x10", is_extended_id=False),
            can.Message(arbitration_id=ob.SYNC_ID, data=b"\x01\x02", is_extended_id=False),
            can.Message(arbitration_id=ob.HEARTBEAT_BASE + rig.cfg.master_node_id, data=b"\x05\x05",
                        is_extended_id=False),
            can.Message(arbitration_id=ob.EMCY_BASE + n, data=b"\x00\x50\x01", is_extended_id=False),
            can.Message(arbitration_id=ob.TPDO1_BASE + n, data=b"\x27\x02", is_extended_id=False),
            can.Message(arbitration_id=ob.TPDO2_BASE + n, data=b"\x00", is_extended_id=False),
            can.Message(arbitration_id=ob.RPDO1_BASE + n, data=b"", is_remote_frame=True, is_extended_id=False),
            can.Message(arbitration_id=0x1ABCDE, data=b"\x00", is_extended_id=True),
        ]
        for m in bad:
            tx.send(m)
        wait_for(lambda: bank.counters.rejected >= 8 and master.rejected >= 4, 5, "both ends to refuse the frames")
        reasons = " | ".join([*bank.counters.reasons, *master.reasons])
        for needle in ("RPDO1 of r_elbow with 3 bytes, its mapping has 6", "NMT command with 1 bytes",
                       "unknown NMT command specifier 0x33", "SDO request with 3 bytes", "SYNC with 2 data bytes",
                       "EMCY with 3 bytes (8)", "TPDO1 with 2 bytes (6)", "remote frame", "extended (29-bit) ID",
                       "own COB-ID"):
            assert needle in reasons, needle
        assert bank.counters.handler_errors == 0
        assert all_in(master.states(), State.OPERATION_ENABLED)
        wait_for(lambda: master.set_targets({"r_elbow": 1.0}) and abs(master.measured()["r_elbow"] - 1.0) < 1e-3,
                 10, "the elbow to still follow its target")


def test_a_missing_drive_fails_the_start_with_its_name():
    cfg = Cia402Config(startup_timeout_s=1.0)
    a, b = (can.Bus(interface="virtual", channel="cia402-missing") for _ in range(2))
    try:
        host = DriveHost(b, cfg, joints=[j for j in JOINTS if j.name != "head_tilt"])  # as if it were unpowered
        master = Cia402Master(a, cfg)
        with pytest.raises(Cia402Error, match=r"drive head_tilt \(node 2\) does not answer SDO"):
            master.start()
        master.close()  # idempotent after the failed start
        host.close()
    finally:
        a.shutdown()
        b.shutdown()


class TestCia402RemoteBridge(TestCia402Virtual):
    """The same through the python-can-remote bridge on 127.0.0.1 (separate sockets, as between processes)."""

    @pytest.fixture(autouse=True)
    def bridge(self, tmp_path):
        port = free_port()
        self.can_cfg = load_config(overrides=[f"can.bridge_port={port}", 'can.bridge_channel="cia402-remote"',
                                              f'can.channel="ws://127.0.0.1:{port}/"',
                                              f'can.bridge_token_file="{tmp_path / "canbus.token"}"'], environ={}).can
        b = Bridge(self.can_cfg)
        yield b
        b.close()

    def open_buses(self, request):
        return tuple(open_bus(self.can_cfg) for _ in range(3))

    def rig_config(self) -> Cia402Config:
        # SYNC at 100 Hz is ~4,000 frames/s, more than the Python WebSocket bridge relays in time on a loaded
        # 2-core machine (frames queue up, heartbeats come late); the same logic at 25 Hz is ~850 frames/s.
        return Cia402Config(sync_rate_hz=25.0, master_heartbeat_ms=40, consumer_heartbeat_ms=CONSUMER_MS,
                            velocity_every_n_sync=4, sdo_timeout_s=2.0)
