"""The systemd notify protocol against a real AF_UNIX datagram socket and a real process."""
from __future__ import annotations

import os
import signal
import socket
import time

from common.cli.process import Health
from common.sd_notify import Notifier
from helpers import Proc

#: A process built by run_process whose constructor waits for a gate file and whose loop is unhealthy
#: while a flag file exists.
APP = """
import os, sys, time
from common.cli.process import beat, run_process
from common.config import load_config

GATE, SICK = sys.argv[1], sys.argv[2]

class App:
    def __init__(self, cfg, stop, stack):
        self.stop = stop
        print("constructing", flush=True)
        while not os.path.exists(GATE):
            time.sleep(0.01)
        print("constructed", flush=True)

    def run(self):
        sick = False
        while not self.stop.wait(0.02):
            now = os.path.exists(SICK)
            if now != sick:
                print("unhealthy" if now else "healthy", flush=True)
                sick = now
            beat(healthy=not sick)

sys.exit(run_process("notifytest", load_config(environ={}), App))
"""


class NotifySocket:
    """The service manager's end: a bound AF_UNIX datagram socket collecting messages."""

    def __init__(self, path) -> None:
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(path))
        self.path = str(path)

    def recv(self, timeout_s: float) -> dict[str, str] | None:
        self.sock.settimeout(timeout_s)
        try:
            data = self.sock.recv(4096)
        except (socket.timeout, BlockingIOError):
            return None
        return dict(line.split("=", 1) for line in data.decode().splitlines())

    def drain(self) -> list[dict[str, str]]:
        out = []
        while (m := self.recv(0.0001)) is not None:
            out.append(m)
        return out

    def wait(self, key: str, timeout_s: float) -> dict[str, str]:
        field, _, value = key.partition("=")
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            m = self.recv(max(0.01, end - time.monotonic()))
            if m is not None and m.get(field) == value:
                return m
        raise AssertionError(f"no {key} within {timeout_s} s")

    def close(self) -> None:
        self.sock.close()


def test_ready_after_construction_and_watchdog_only_while_healthy(tmp_path):
    ns = NotifySocket(tmp_path / "notify")
    gate, sick = tmp_path / "gate", tmp_path / "sick"
    watchdog_s = 0.4
    p = Proc("notifytest", ["-c", APP, str(gate), str(sick)],
             env={"NOTIFY_SOCKET": ns.path, "WATCHDOG_USEC": str(int(watchdog_s * 1e6))})
    try:
        p.wait_line("constructing", 60)
        assert ns.drain() == []  # nothing, READY=1 above all, while the constructor has not returned
        gate.touch()
        ready = ns.wait("READY=1", 30)
        assert ready["MAINPID"] == str(p.proc.pid)
        p.wait_line("hubot-notifytest: up", 10)
        assert "constructed" in p.output.split("hubot-notifytest: up")[0]
        # Healthy: WATCHDOG=1 keeps coming, well within the deadline.
        for _ in range(3):
            ns.wait("WATCHDOG=1", watchdog_s)
        sick.touch()
        p.wait_line("unhealthy", 10)
        ns.drain()
        # Unhealthy: silence for several deadlines, which a service manager treats as a hang.
        assert all("WATCHDOG" not in m for m in iter(lambda: ns.recv(3 * watchdog_s), None)), "watchdog fed while sick"
        sick.unlink()
        p.wait_line("healthy", 10)
        ns.wait("WATCHDOG=1", 5 * watchdog_s)
        p.proc.send_signal(signal.SIGTERM)
        ns.wait("STOPPING=1", 30)
        assert p.proc.wait(timeout=30) == 0
    finally:
        p.ensure_dead()
        ns.close()


def test_an_abstract_socket_address_is_reached(tmp_path):
    name = f"hubot-test-{os.getpid()}"
    server = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    server.bind(b"\0" + name.encode())
    try:
        n = Notifier({"NOTIFY_SOCKET": "@" + name})
        assert n.ready("up")
        server.settimeout(5)
        assert server.recv(4096).decode().splitlines()[:2] == ["READY=1", "STATUS=up"]
        n.close()
    finally:
        server.close()


def test_without_a_notify_socket_everything_is_a_no_op():
    n = Notifier({})
    assert not n.enabled and not n.ready() and not n.watchdog() and n.watchdog_s is None
    h = Health(n)
    h.beat()
    assert h.beats == 0


def test_watchdog_for_another_pid_is_ignored_and_beats_are_paced(tmp_path):
    assert Notifier({"NOTIFY_SOCKET": "x", "WATCHDOG_USEC": "1000000", "WATCHDOG_PID": "1"}).watchdog_s is None
    ns = NotifySocket(tmp_path / "n")
    try:
        now = [0.0]
        h = Health(Notifier({"NOTIFY_SOCKET": ns.path, "WATCHDOG_USEC": "1000000"}), clock=lambda: now[0])
        for _ in range(100):  # a 1 kHz loop over 0.1 s: one beat, not a hundred
            h.beat()
            now[0] += 0.001
        now[0] = 0.3
        h.beat()
        h.beat(healthy=False)
        now[0] = 0.6
        h.beat(healthy=False)  # unhealthy: nothing, however long it has been
        assert h.beats == 2 and len(ns.drain()) == 2
    finally:
        ns.close()
