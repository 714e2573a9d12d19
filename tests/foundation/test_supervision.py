"""The supervisor's restart policy on small real processes: crash, hang, clear error, start limit, stop order."""
from __future__ import annotations

import os
import signal
import sys
import threading

from common.cli.child import Child, NotifyInbox
from common.cli.supervisor import Supervisor
from common.config import load_config
from helpers import REPO, free_port, wait_for

#: A child built by run_process: READY=1 after construction, a heartbeat per loop; it exits with
#: the code in the file named by argv[2] (when present) and otherwise runs until SIGINT.
CHILD = """
import os, sys, time
sys.path.insert(0, sys.argv[1])
from common.cli.process import beat, run_process
from common.config import load_config

class App:
    def __init__(self, cfg, stop, stack):
        self.stop = stop

    def run(self):
        while not self.stop.wait(0.05):
            beat()
            if os.path.exists(sys.argv[2]):
                code = int(open(sys.argv[2]).read() or 0)
                os.unlink(sys.argv[2])
                sys.exit(code)
        print("clean stop", flush=True)

sys.exit(run_process("toy", load_config(environ={}), App))
"""


def _ask_exit(path, code: int) -> None:
    """Ask a toy child to exit with ``code``: written whole, then renamed into place.

    A plain write_text creates the file empty first; a child reading it in that moment exits 0.
    """
    tmp = path.with_suffix(".part")
    tmp.write_text(str(code))
    os.replace(tmp, path)


def _supervisor(tmp_path, names, requires=None, **settings) -> Supervisor:
    overrides = [f'zenoh.entry="tcp/127.0.0.1:{free_port()}"', "can.interface=virtual"]
    overrides += [f"supervise.{k}={v}" for k, v in settings.items()]
    sup = Supervisor(load_config(overrides=overrides, environ={}), [], tmp_path / "logs", echo=False, with_sensing=False)
    for c in sup.children:
        c.notify.close()
    sup.children = []
    for name in names:
        child = Child(name, [sys.executable, "-c", CHILD, str(REPO), str(tmp_path / f"{name}.exit")],
                      tmp_path / "logs" / f"{name}.log", requires=tuple((requires or {}).get(name, ())), zenoh=False)
        child.notify = NotifyInbox(sup._notify_dir / f"{name}.sock")
        sup.children.append(child)
    return sup


class Watching:
    """Run ``Supervisor.watch`` on a thread, collecting what it says.

    The thread outlives the children it started: a child's parent-death signal fires when the
    thread that forked it ends (prctl(2)), which in ``hubot up`` is the main thread.
    """

    def __init__(self, sup: Supervisor) -> None:
        self.sup, self.lines, self.result = sup, [], []
        self.stop, self.done = threading.Event(), threading.Event()
        sup.start(self.lines.append)

        def run():
            self.result.append(sup.watch(self.stop))
            self.done.wait(30)
        self.thread = threading.Thread(target=run, daemon=True)
        self.thread.start()

    def said(self, text: str) -> bool:
        return any(text in line for line in list(self.lines))

    def close(self) -> dict:
        self.stop.set()
        wait_for(lambda: self.result, 10, "watch to return")
        try:
            return self.sup.stop()
        finally:
            self.done.set()
            self.thread.join(10)


def test_a_crashed_child_is_restarted_with_a_doubling_delay_and_the_others_keep_running(tmp_path):
    sup = _supervisor(tmp_path, ["a", "b"], restart_delay_s=0.2, start_limit_burst=5)
    w = Watching(sup)
    try:
        a, b = sup.children
        b_pid = b.pid
        for n, delay in ((1, "0.2"), (2, "0.4"), (3, "0.8")):
            pid = a.pid
            _ask_exit(tmp_path / "a.exit", 3)
            wait_for(lambda: w.said(f"a exited with code 3; restart {n} of 5 in 60 s, in {delay} s"), 20, f"failure {n}")
            wait_for(lambda: a.pid != pid and a.state == "running", 20, f"restart {n}")
        assert b.pid == b_pid and b.exit_code() is None  # untouched
        assert not w.result
    finally:
        codes = w.close()
    assert codes == {"a": 0, "b": 0}, (codes, "\n".join(w.lines))


def test_a_hung_child_is_killed_and_restarted(tmp_path):
    sup = _supervisor(tmp_path, ["a"], watchdog_s=0.6, restart_delay_s=0.1)
    w = Watching(sup)
    try:
        (a,) = sup.children
        pid = a.pid
        os.kill(pid, signal.SIGSTOP)
        wait_for(lambda: w.said("a hung: no heartbeat for"), 20, "the hang to be seen")
        wait_for(lambda: a.pid != pid and a.state == "running", 20, "the restart")
        # READY=1 makes it "running"; its first heartbeat follows from its loop, a moment later.
        wait_for(lambda: a.notify.beats > 0, 20, "the restarted child's heartbeat")
    finally:
        w.close()


def test_a_three_second_stall_is_a_pause_not_a_hang_with_the_default_settings(tmp_path):
    sup = _supervisor(tmp_path, ["a"])  # supervise.watchdog_s as shipped (and as the units' WatchdogSec)
    w = Watching(sup)
    try:
        (a,) = sup.children
        wait_for(lambda: a.state == "running" and a.notify.beats > 0, 20, "the child's first heartbeat")
        pid = a.pid
        os.kill(pid, signal.SIGSTOP)
        try:
            stopped = threading.Event()
            stopped.wait(3.0)  # the fault itself: three seconds without the CPU
        finally:
            os.kill(pid, signal.SIGCONT)
        beats = a.notify.beats
        wait_for(lambda: a.notify.beats > beats, 20, "a heartbeat after the stall")
        assert a.pid == pid and not w.said("hung"), "\n".join(w.lines)
    finally:
        w.close()


def test_exit_2_and_the_start_limit_stop_the_stack(tmp_path):
    sup = _supervisor(tmp_path, ["a", "b"], restart_delay_s=0.1, start_limit_burst=1)
    w = Watching(sup)
    try:
        a, b = sup.children
        _ask_exit(tmp_path / "a.exit", 1)
        wait_for(lambda: w.said("a exited with code 1; restart 1 of 1"), 20, "the first restart")
        wait_for(lambda: a.state == "running", 20, "a to be up again")
        _ask_exit(tmp_path / "a.exit", 1)
        wait_for(lambda: w.result, 20, "the supervisor to give up")
        assert w.result[0] is a and "over its start limit" in a.describe_failure()
    finally:
        w.close()
    sup2 = _supervisor(tmp_path, ["c"])
    w2 = Watching(sup2)
    try:
        _ask_exit(tmp_path / "c.exit", 2)  # a clear error of ours: a restart cannot fix it
        wait_for(lambda: w2.result, 20, "the supervisor to stop at exit 2")
        assert "c exited with code 2" in w2.result[0].describe_failure() and not w2.said("restart 1")
    finally:
        w2.close()


def test_a_required_child_restarts_its_dependents_first_and_starts_before_them(tmp_path):
    sup = _supervisor(tmp_path, ["bus", "user"], requires={"user": ("bus",)}, restart_delay_s=0.1)
    w = Watching(sup)
    try:
        bus, user = sup.children
        user_pid = user.pid
        os.kill(bus.pid, signal.SIGKILL)
        wait_for(lambda: w.said("restarting user with bus, which it requires"), 20, "the dependent's restart")
        wait_for(lambda: user.pid != user_pid and user.state == "running" and bus.state == "running", 30, "both up")
        assert [l for l in w.lines if l.startswith("restarting ")][-2:] == [
            f"restarting bus (pid {bus.pid})", f"restarting user (pid {user.pid})"]  # the bus first
    finally:
        codes = w.close()
    assert codes == {"bus": 0, "user": 0}, codes
