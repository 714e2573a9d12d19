"""What happens when processes die or cannot start: servos hold, children are reaped, errors are clear."""
from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import time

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
    up = Proc("hubot up", ["-m", "hubot.cli", "up", *flags, "--no-camera", "--events",
                           "--log-dir", str(tmp_path / "logs")])
    try:
        up.wait_line("all up", 120)
        # --events prints what the motion process announces, here a mode change made by hand.
        set_mode = subprocess.run([sys.executable, "-m", "hubot.cli", "mode", "set", "imitation",
                                   "--connect", f"tcp/127.0.0.1:{zport}"], capture_output=True, text=True, timeout=60)
        assert set_mode.returncode == 0, set_mode.stderr
        up.wait_line("mode_changed previous=auto mode=imitation", 30)
        pids = _pids_in(up.output)
        assert {"canbus", "motion", "sim", "sensing"} <= set(pids), up.output
        assert all(_alive(pid) for pid in pids.values())
        assert up.interrupt(30) == 0, up.output
        wait_for(lambda: not any(_alive(pid) for pid in pids.values()), 10, "every child to be gone")
        assert "exit 0" in up.output and "exit -9" not in up.output, up.output
        assert re.search(r"stopped canbus \(exit 0\), motion \(exit 0\), sim \(exit 0\), sensing \(exit 0\)", up.output)
        # A clean Ctrl-C leaves no traceback anywhere: the bridge stops after the processes that use it.
        for log in (tmp_path / "logs").glob("*.log"):
            assert "Traceback" not in log.read_text(), f"{log.name}:\n{log.read_text()[-3000:]}"
    finally:
        up.ensure_dead()


def test_hubot_up_says_which_child_failed(tmp_path):
    zport = free_port()
    blocker = socket.socket()
    blocker.bind(("127.0.0.1", zport))
    blocker.listen()
    try:
        up = Proc("hubot up", ["-m", "hubot.cli", "up", *stack_flags(zport, free_port(), tmp_path),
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


def test_a_signal_that_lands_inside_the_wait_on_the_shutdown_event_still_stops_the_process():
    # The main thread holds the event's condition lock for a moment on each wake of `wait()`; a handler
    # that took the same lock there deadlocked the process (a sim that never exited on SIGINT). Calling the
    # handler with that lock held is the same moment, made certain.
    code = ("import signal\n"
            "from common.lifecycle import ShutdownSignal\n"
            "s = ShutdownSignal()\n"
            "with s.event._cond:\n"
            "    s._handle(signal.SIGTERM, None)\n"
            "print('stopping' if s.wait(10) else 'still running', flush=True)\n")
    p = Proc("signal in wait", ["-c", code])
    try:
        p.wait_line("stopping", 20)
        assert p.proc.wait(timeout=10) == 0
    finally:
        p.ensure_dead()


def test_kill9_of_hubot_up_leaves_no_orphans(tmp_path):
    up = Proc("hubot up", ["-m", "hubot.cli", "up", *stack_flags(free_port(), free_port(), tmp_path),
                           "--no-camera", "--no-sensing", "--log-dir", str(tmp_path / "logs")])
    try:
        up.wait_line("all up", 120)
        pids = _pids_in(up.output)
        assert {"canbus", "motion", "sim"} <= set(pids), up.output
        up.kill9()
        wait_for(lambda: not any(_alive(pid) for pid in pids.values()), 20, "every child to stop with its supervisor")
    finally:
        up.ensure_dead()


# -- the fault suite: kill -9 and SIGSTOP/SIGCONT of each process under `hubot up` --------------------------

#: Short supervision times so the suite stays quick; a SIGSTOP shorter than watchdog_s is a pause, not a hang.
FAULT_SETTINGS = ["supervise.watchdog_s=2.5", "supervise.liveliness_timeout_s=2.5", "supervise.restart_delay_s=0.2"]
#: A joint may exceed its speed limit by this factor (PyBullet tracking) plus this much (rad/s), never more.
SPEED_TOLERANCE, SPEED_SLACK_RAD_S = 1.15, 0.05
PAUSE_S = 1.5  # longer than the Zenoh lease (1 s): the others notice; shorter than watchdog_s: no restart


class TruthRecorder:
    """Every hubot/sim/truth sample: (sim_time_s, joints) for the no-jump check."""

    def __init__(self, session, key: str) -> None:
        import threading
        from common.messages import SimTruth
        self.samples: list[tuple[float, dict[str, float]]] = []
        self._lock = threading.Lock()

        def on(sample):
            t = SimTruth.decode(sample.payload.to_bytes())
            with self._lock:
                self.samples.append((t.sim_time_s, dict(t.joints), t.stamp))
        self.sub = session.declare_subscriber(key, on)

    def count(self) -> int:
        with self._lock:
            return len(self.samples)

    def worst_overspeed(self) -> tuple[float, str]:
        """The largest ratio of a joint's measured speed to its limit, within each sim run (a restart resets time)."""
        from common.joints import BY_NAME
        with self._lock:  # in publication order (a sample routed another way may arrive late)
            samples = sorted(self.samples, key=lambda s: s[2])
        worst = (0.0, "")
        for i, ((t0, q0, _), (t1, q1, _)) in enumerate(zip(samples, samples[1:])):
            if t1 <= t0:  # a restarted sim: a new world, not a jump
                continue
            for name, x in q1.items():
                if name in q0 and name in BY_NAME:
                    speed = abs(x - q0[name]) / (t1 - t0)
                    ratio = speed / (BY_NAME[name].max_velocity_rad_s * SPEED_TOLERANCE + SPEED_SLACK_RAD_S)
                    if ratio > worst[0]:
                        around = "; ".join(f"t={t:.3f} wall={w % 100:.3f} q={q.get(name, 0):.3f}"
                                           for t, q, w in samples[max(0, i - 3):i + 4])
                        worst = (ratio, f"{name} {speed:.2f} rad/s at sim t={t1:.2f} (samples around: {around})")
        return worst


def _latest_pid(output: str, name: str) -> int:
    pids = re.findall(rf"(?:started|restarting) {name} \(pid (\d+)\)", output)
    return int(pids[-1])


def _kb_intact(data_dir) -> None:
    import sqlite3
    files = list(data_dir.rglob("*.db"))
    assert files, f"no knowledge base under {data_dir}"
    for f in files:
        with sqlite3.connect(f"file:{f}?mode=ro", uri=True) as db:
            assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok", f


def _fault_stack(tmp_path):
    from common.config import load_config
    from common.keys import KeySpace
    from common.zenoh_session import open_session
    zport, bport = free_port(), free_port()
    flags = stack_flags(zport, bport, tmp_path) + [a for s in FAULT_SETTINGS for a in ("--set", s)]
    flags += ["--set", f'can.bridge_token_file="{tmp_path / "canbus.token"}"']  # this stack's own bridge token
    up = Proc("hubot up", ["-m", "hubot.cli", "up", *flags, "--no-camera", "--diagnostic", "wave", "--events",
                           "--log-dir", str(tmp_path / "logs")])
    cfg = load_config(overrides=[f'zenoh.entry="tcp/127.0.0.1:{zport}"'], environ={})
    return up, open_session(cfg.zenoh), KeySpace(cfg.zenoh.prefix)


def _sim_state(session, keys):
    import json
    from common.zenoh_session import get_one
    payload = get_one(session, keys.sim_state, timeout_s=1.0)
    return None if payload is None else json.loads(payload)


def _motion_state(session, keys):
    import json
    from common.zenoh_session import get_one
    payload = get_one(session, keys.motion_state, timeout_s=1.0)
    return None if payload is None else json.loads(payload)


def _all_hold(session, keys) -> bool:
    s = _sim_state(session, keys)
    return bool(s) and all(v["watchdog_hold"] for v in s["servos"].values())


def _following(session, keys) -> bool:
    m = _motion_state(session, keys)
    return bool(m) and m["servos_alive"] == m["servos_total"] and not _all_hold(session, keys)


@pytest.mark.parametrize("fault", ["kill9", "pause"])
def test_fault_suite_under_hubot_up(tmp_path, fault):
    """Each process in turn: servos hold, the others notice, the supervisor restarts what died, no joint jumps."""
    up, session, keys = _fault_stack(tmp_path)
    truth = None
    try:
        up.wait_line("all up", 120)
        truth = TruthRecorder(session, keys.sim_truth)
        wait_for(lambda: _following(session, keys), 60, "the servos to follow motion")
        for name in ("canbus", "sim", "sensing", "motion"):
            pid = _latest_pid(up.output, name)
            lost_before = up.output.count(f"peer_lost process={name}")
            if fault == "kill9":
                os.kill(pid, 9)
                up.wait_line(f"{name} exited with code -9", 20)
                if name == "motion":  # the servos hold until the restarted motion streams again
                    wait_for(lambda: _all_hold(session, keys), 10, "every servo to hold with motion dead")
                elif name != "canbus":  # motion notices the peer is gone
                    wait_for(lambda: up.output.count(f"peer_lost process={name}") > lost_before, 20,
                             f"motion to report {name} lost")
                wait_for(lambda: _latest_pid(up.output, name) != pid, 30, f"{name} to be restarted")
                up.wait_line(f"{name} is up again (pid {_latest_pid(up.output, name)})", 60)
            else:
                os.kill(pid, 19)  # SIGSTOP
                try:
                    if name in ("canbus", "motion"):  # no commands reach the servos: they hold
                        wait_for(lambda: _all_hold(session, keys), 10, f"every servo to hold with {name} stopped")
                    else:  # motion notices the peer is gone within the lease
                        wait_for(lambda: up.output.count(f"peer_lost process={name}") > lost_before, 10,
                                 f"motion to report {name} lost")
                    time.sleep(max(0.0, PAUSE_S - 1.0))  # the pause itself: the fault being injected
                finally:
                    os.kill(pid, 18)  # SIGCONT
            wait_for(lambda: _following(session, keys), 60, f"the loop to resume after {fault} of {name}")
            n = truth.count()
            wait_for(lambda: truth.count() > n + 10, 30, "fresh sim truth")
        if fault == "pause":
            assert "restarting" not in up.output, up.output  # a pause shorter than the watchdog is not a hang
        ratio, where = truth.worst_overspeed()
        print(f"\n{fault}: {truth.count()} truth samples; fastest joint vs its limit: {ratio:.2f} ({where})")
        print("\n".join(l for l in up.lines if "hubot up:" in l and "event" not in l))
        assert ratio <= 1.0, f"a joint moved faster than its limit after a fault: {where}"
        assert up.interrupt(60) == 0, up.output
        assert "Traceback" not in up.output
        _kb_intact(tmp_path)
    finally:
        if truth is not None:
            truth.sub.undeclare()
        session.close()
        up.ensure_dead()


def test_a_hung_child_is_killed_and_restarted_and_one_over_its_start_limit_stops_the_stack(tmp_path):
    """SIGSTOP past the watchdog: restarted as hung; a child that keeps dying stops the stack with one clear message."""
    zport, bport = free_port(), free_port()
    flags = stack_flags(zport, bport, tmp_path) + ["--set", "supervise.watchdog_s=1.5", "--set",
                                                   "supervise.start_limit_burst=1", "--set", "supervise.restart_delay_s=0.2",
                                                   "--set", f'can.bridge_token_file="{tmp_path / "canbus.token"}"']
    up = Proc("hubot up", ["-m", "hubot.cli", "up", *flags, "--no-camera", "--no-sensing",
                           "--log-dir", str(tmp_path / "logs")])
    try:
        up.wait_line("all up", 120)
        pid = _latest_pid(up.output, "sim")
        os.kill(pid, 19)  # SIGSTOP, never continued: a hang
        up.wait_line("sim hung: no heartbeat for", 30)
        wait_for(lambda: not _alive(pid), 10, "the hung sim to be killed")
        up.wait_line("sim is up again", 60)
        os.kill(_latest_pid(up.output, "sim"), 9)  # the second failure within the window: over the limit
        assert up.proc.wait(timeout=60) == 1
        assert "sim exited with code -9 (1 restarts in 60 s: over its start limit)" in up.output, up.output
        assert "motion (exit 0)" in up.output and "canbus (exit 0)" in up.output, up.output
    finally:
        up.ensure_dead()
