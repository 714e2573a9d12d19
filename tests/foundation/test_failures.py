"""What happens when processes die or cannot start: servos hold, children are reaped, errors are clear."""
from __future__ import annotations

import os
import re
import socket
import subprocess
import sys

import pytest

from common.can import protocol as proto
from common.joints import JOINTS
from helpers import REPO, Proc, free_port, stack_flags, wait_for
from stack import Stack

pytestmark = pytest.mark.slow


def hold_latencies(frames) -> dict[int, float]:
    """Per node: time from its last JointCommand to its first JointState flagging the watchdog hold."""
    last_cmd: dict[int, float] = {}
    out: dict[int, float] = {}
    for t, f in frames:
        if isinstance(f, proto.JointCommandFrame):
            last_cmd[f.node_id] = t
            out.pop(f.node_id, None)
        elif isinstance(f, proto.JointStateFrame) and f.watchdog_hold and f.node_id in last_cmd and f.node_id not in out:
            out[f.node_id] = t - last_cmd[f.node_id]
    return out


def test_kill9_of_motion_makes_every_servo_hold(tmp_path):
    stack = Stack(tmp_path, motion_args=["--diagnostic", "wave"])
    try:
        wait_for(lambda: (m := stack.state("motion")) and m["servos_alive"] == len(JOINTS), 30, "servos alive")
        wait_for(lambda: len({f.node_id for _, f in stack.monitor.decoded() if isinstance(f, proto.JointCommandFrame)})
                 == len(JOINTS), 30, "commands for every joint on the bus")
        stack.procs["motion"].kill9()
        wait_for(lambda: len(hold_latencies(stack.monitor.decoded())) == len(JOINTS), 10, "every servo to report a hold")
        lat = hold_latencies(stack.monitor.decoded())
        worst_ms = max(lat.values()) * 1000
        print(f"\nwatchdog hold after kill -9: worst {worst_ms:.1f} ms, "
              f"median {sorted(lat.values())[len(lat) // 2] * 1000:.1f} ms (timeout {stack.cfg.can.watchdog_timeout_ms} ms)")
        sim = stack.state("sim")
        assert all(s["watchdog_hold"] for s in sim["servos"].values())
        # On the servos' own clock a hold never comes before the timeout has run out.
        assert all(s["hold_after_ms"] >= stack.cfg.can.watchdog_timeout_ms for s in sim["servos"].values()), sim["servos"]
    finally:
        codes = stack.close()
    assert codes["sim"] == 0 and codes["canbus"] == 0


def _pids_in(text: str) -> dict[str, int]:
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"started (\w+) \(pid (\d+)\)", text)}


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_hubot_up_then_sigint_stops_every_child(tmp_path):
    zport = free_port()
    flags = stack_flags(zport, free_port(), tmp_path)
    up = Proc("hubot up", ["-m", "common.cli.hubot", "up", *flags, "--no-camera", "--events",
                           "--log-dir", str(tmp_path / "logs")])
    try:
        up.wait_line("all up", 120)
        # --events prints what the motion process announces, here a mode change made by hand.
        set_mode = subprocess.run([sys.executable, "-m", "common.cli.hubot", "mode", "set", "imitation",
                                   "--connect", f"tcp/127.0.0.1:{zport}"], capture_output=True, text=True, timeout=60)
        assert set_mode.returncode == 0, set_mode.stderr
        up.wait_line("mode_changed previous=auto mode=imitation", 30)
        pids = _pids_in(up.output)
        assert {"canbus", "motion", "sim", "sensing"} <= set(pids), up.output
        assert all(_alive(pid) for pid in pids.values())
        assert up.interrupt(30) == 0, up.output
        wait_for(lambda: not any(_alive(pid) for pid in pids.values()), 10, "every child to be gone")
        assert "exit 0" in up.output and "exit -9" not in up.output, up.output
    finally:
        up.ensure_dead()


def test_hubot_up_says_which_child_failed(tmp_path):
    zport = free_port()
    blocker = socket.socket()
    blocker.bind(("127.0.0.1", zport))
    blocker.listen()
    try:
        up = Proc("hubot up", ["-m", "common.cli.hubot", "up", *stack_flags(zport, free_port(), tmp_path),
                               "--no-camera", "--no-sensing", "--log-dir", str(tmp_path / "logs")])
        code = up.proc.wait(timeout=120)
        assert code == 1
        assert "motion exited with code 2" in up.output and "already listening" in up.output, up.output
    finally:
        blocker.close()


def test_a_taken_port_is_a_clear_error_not_a_traceback(tmp_path):
    port = free_port()
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))
        s.listen()
        out = subprocess.run([sys.executable, "-m", "common.can.bridge", "--set", f"can.bridge_port={port}"],
                             capture_output=True, text=True, timeout=60, cwd=REPO)
    assert out.returncode == 2
    assert f"127.0.0.1:{port} is already in use" in out.stderr and "Traceback" not in out.stderr


def test_a_missing_can_bridge_is_a_clear_error(tmp_path):
    out = subprocess.run([sys.executable, "-m", "motion_cpu.main", "--connect", f"tcp/127.0.0.1:{free_port()}",
                          "--can-interface", "remote", "--can-channel", f"ws://127.0.0.1:{free_port()}/"],
                         capture_output=True, text=True, timeout=60, cwd=REPO)
    assert out.returncode == 2
    assert "no CAN bridge answers" in out.stderr and "hubot-canbus" in out.stderr and "Traceback" not in out.stderr


def test_a_restarted_motion_process_takes_the_servos_back(tmp_path):
    stack = Stack(tmp_path, motion_args=["--diagnostic", "wave"])
    try:
        wait_for(lambda: (m := stack.state("motion")) and m["servos_alive"] == len(JOINTS), 30, "servos alive")
        assert stack.procs["motion"].interrupt() == 0
        wait_for(lambda: all(s["watchdog_hold"] for s in stack.state("sim")["servos"].values()), 10,
                 "every servo to hold while no motion process runs")
        stack.procs["motion"] = Proc("motion", ["-m", "motion_cpu.main", *stack.flags, "--diagnostic", "wave"])
        stack.procs["motion"].wait_line("hubot-motion: up", 30)
        # The sim reconnects to the new entry point by itself and the new stream releases the holds.
        state = wait_for(lambda: (m := stack.state("motion")) and "sim" in m["peers"] and m, 30, "motion to see the sim again")
        wait_for(lambda: not any(s["watchdog_hold"] for s in stack.state("sim")["servos"].values()), 30,
                 "the servos to follow the new motion process")
        assert state["servos_total"] == len(JOINTS)
    finally:
        codes = stack.close()
    assert codes == {"sim": 0, "motion": 0, "canbus": 0}, codes


def test_first_signal_stops_cleanly_and_a_second_forces_exit():
    code = ("import sys, time\n"
            "from common.lifecycle import ShutdownSignal\n"
            "s = ShutdownSignal()\n"
            "print('ready', flush=True)\n"
            "s.wait()\n"
            "print('stopping slowly', flush=True)\n"
            "time.sleep(60)\n")
    p = Proc("signals", ["-c", code])
    try:
        p.wait_line("ready")
        p.proc.send_signal(2)
        p.wait_line("stopping slowly")
        assert p.proc.poll() is None  # the first signal asked; the process is still finishing
        p.proc.send_signal(2)
        assert p.proc.wait(timeout=10) == 130
    finally:
        p.ensure_dead()


def test_kill9_of_hubot_up_leaves_no_orphans(tmp_path):
    up = Proc("hubot up", ["-m", "common.cli.hubot", "up", *stack_flags(free_port(), free_port(), tmp_path),
                           "--no-camera", "--no-sensing", "--log-dir", str(tmp_path / "logs")])
    try:
        up.wait_line("all up", 120)
        pids = _pids_in(up.output)
        assert {"canbus", "motion", "sim"} <= set(pids), up.output
        up.kill9()
        wait_for(lambda: not any(_alive(pid) for pid in pids.values()), 20, "every child to stop with its supervisor")
    finally:
        up.ensure_dead()
