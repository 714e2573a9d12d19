"""Controller servo driver -> CAN -> sim servo bank -> CAN -> driver, on each bus backend.

The same tests run on ``virtual`` (in-process), on the python-can-remote bridge (what this
machine and CI use in place of SocketCAN) and on SocketCAN ``vcan0`` where it exists.
"""
from __future__ import annotations

import threading
import time

import can
import numpy as np
import pytest

from common.can.bridge import Bridge
from common.config import load_config
from common.joints import BY_NAME, JOINTS, NEUTRAL_POSE_RAD
from helpers import free_port, wait_for
from motion_cpu.actuation.servo_driver import ServoDriver
from sim.servo_bank import ServoBank


class FakeServoHost:
    """Runs a ServoBank on one bus like the sim does, with positions jumping straight to the set-points."""

    def __init__(self, bus: can.BusABC, watchdog_s: float) -> None:
        self.bus, self.bank = bus, ServoBank(watchdog_s)
        self.positions = np.array([NEUTRAL_POSE_RAD[j.name] for j in JOINTS])
        self._stop = threading.Event()
        self.threads = [threading.Thread(target=self._rx, daemon=True), threading.Thread(target=self._loop, daemon=True)]
        for t in self.threads:
            t.start()

    def _rx(self):
        while not self._stop.is_set():
            msg = self.bus.recv(0.05)
            if msg is not None:
                self.bank.handle(msg, time.monotonic())

    def _loop(self):
        n = 0
        while not self._stop.wait(0.01):
            self.bank.tick(time.monotonic(), self.positions)
            self.positions = self.bank.setpoints()[0]
            changed = self.bank.take_changed()
            frames = self.bank.state_frames(self.positions, np.zeros(len(JOINTS)), only=None if n % 2 == 0 else changed)
            if n % 10 == 0:
                frames += self.bank.heartbeat_frames()
            for m in frames:
                self.bus.send(m)
            n += 1

    def close(self):
        self._stop.set()
        for t in self.threads:
            t.join(2)


class TestServoChainVirtual:
    """Back-to-back on python-can's in-process virtual bus."""

    def open_pair(self, request) -> tuple[can.BusABC, can.BusABC]:
        channel = f"chain-{request.node.name}"
        return (can.Bus(interface="virtual", channel=channel), can.Bus(interface="virtual", channel=channel))

    @pytest.fixture
    def chain(self, request):
        cfg = load_config(environ={}).can
        a, b = self.open_pair(request)
        host = FakeServoHost(b, cfg.watchdog_timeout_ms / 1000)
        wanted = {"r_elbow": 1.5, "r_shoulder_pitch": 2.0, "head_pan": 9.0, "l_elbow": float("nan")}
        driver = ServoDriver(a, cfg, lambda now: dict(wanted)).start()
        yield driver, host, wanted
        driver.close()
        host.close()
        a.shutdown()
        b.shutdown()

    def test_commands_reach_the_servos_and_states_come_back(self, chain):
        driver, host, _ = chain
        wait_for(lambda: driver.measured()["r_elbow"] is not None and abs(driver.measured()["r_elbow"] - 1.5) < 1e-3,
                 10, "the elbow's JointState to report 1.5 rad")
        assert driver.measured()["r_shoulder_pitch"] == pytest.approx(2.0, abs=1e-3)

    def test_limits_clamp_and_nan_is_rejected_on_both_sides(self, chain):
        driver, host, _ = chain
        wait_for(lambda: driver.cycles > 5, 10, "a few command cycles")
        pan = BY_NAME["head_pan"]
        assert driver.sent["head_pan"] == pytest.approx(pan.upper_rad)          # the sender clamps
        assert host.bank.setpoints()[0][0] == pytest.approx(pan.upper_rad, abs=1e-4)  # and the servo agrees
        assert driver.sent["l_elbow"] == pytest.approx(NEUTRAL_POSE_RAD["l_elbow"])  # NaN kept the last good target
        assert driver.rejected_targets >= 5

    def test_servos_hold_when_the_stream_stops_and_health_shows_it(self, chain):
        driver, host, _ = chain
        wait_for(lambda: all(j["alive"] for j in driver.joints_report(time.monotonic()).values()), 10, "every servo alive")
        driver.close()  # the stream stops; this side keeps listening through the host's frames
        wait_for(lambda: all(n.watchdog_hold for n in host.bank.nodes.values()), 5, "every servo to hold")

    def test_estop_latches_and_releases(self, chain):
        driver, host, _ = chain
        wait_for(lambda: driver.cycles > 3, 10, "commands flowing")
        driver.engage_estop()
        wait_for(lambda: host.bank.estop, 5, "the servos to latch the e-stop")
        wait_for(lambda: driver.health[BY_NAME["r_elbow"].node_id].estop_latched, 5, "JointState to report the latch")
        driver.release_estop()
        wait_for(lambda: not host.bank.estop, 5, "the release")
        wait_for(lambda: not host.bank.nodes[BY_NAME["r_elbow"].node_id].watchdog_hold, 5, "commands to resume")


class TestServoChainRemoteBridge(TestServoChainVirtual):
    """The same, through the python-can-remote bridge on 127.0.0.1 (separate sockets, as between processes)."""

    @pytest.fixture(autouse=True)
    def bridge(self):
        port = free_port()
        cfg = load_config(overrides=[f"can.bridge_port={port}", 'can.bridge_channel="chain-remote"'], environ={}).can
        b = Bridge(cfg)
        self.url = b.url
        yield b
        b.close()

    def open_pair(self, request):
        return (can.Bus(interface="remote", channel=self.url), can.Bus(interface="remote", channel=self.url))


@pytest.mark.socketcan
class TestServoChainSocketCan(TestServoChainVirtual):
    """The same on SocketCAN vcan0 (hardware-in-loop set-up: deploy/vcan-setup.sh)."""

    def open_pair(self, request):
        return (can.Bus(interface="socketcan", channel="vcan0"), can.Bus(interface="socketcan", channel="vcan0"))
