"""``hubot up``: start the CAN bridge, motion, sim and sensing as child processes and watch them.

Children run in their own sessions, so a terminal Ctrl-C reaches only the supervisor,
which forwards exactly one SIGINT to each, waits, and kills what is left. On Linux each
child also gets SIGTERM if the supervisor itself dies (``kill -9``), so none is orphaned.
"""
from __future__ import annotations

import collections
import ctypes
import ctypes.util
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from common.config import Config
from common.errors import HubotError
from common.keys import KeySpace
from common.zenoh_session import alive_processes, open_session

STOP_TIMEOUT_S = 8.0
PR_SET_PDEATHSIG = 1


class StartupError(HubotError):
    """A child process failed to start or came up broken."""


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM it if the supervisor dies, even by ``kill -9`` (Linux)."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


@dataclass
class Child:
    """One supervised process, its log file and the tail of its output."""

    name: str
    argv: list[str]
    log_path: Path
    proc: subprocess.Popen | None = None
    tail: collections.deque = field(default_factory=lambda: collections.deque(maxlen=15))

    def start(self, echo: bool) -> None:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(self.argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                     start_new_session=True, env=env, text=True, bufsize=1,
                                     preexec_fn=_die_with_parent)
        threading.Thread(target=self._pump, args=(echo,), name=f"log-{self.name}", daemon=True).start()

    def _pump(self, echo: bool) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        with self.log_path.open("a", encoding="utf-8") as log:
            for line in self.proc.stdout:
                log.write(line)
                log.flush()
                self.tail.append(line.rstrip())
                if echo:
                    print(f"[{self.name}] {line.rstrip()}", flush=True)

    def exit_code(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def stop(self) -> None:
        """One SIGINT; the caller waits and escalates."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)

    def describe_failure(self) -> str:
        lines = "\n".join(f"    {line}" for line in self.tail) or "    (no output)"
        return f"{self.name} exited with code {self.exit_code()}; its last output ({self.log_path}):\n{lines}"


def _port_open(host: str, port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex((host, port)) == 0


def _wait(predicate, deadline_s: float, children: list[Child], step_s: float = 0.1) -> bool:
    """Poll ``predicate`` until true or the deadline; fail early if a child died."""
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        for c in children:
            if c.exit_code() is not None:
                raise StartupError(c.describe_failure())
        if predicate():
            return True
        time.sleep(step_s)
    return False


class Supervisor:
    """Starts the stack in dependency order and stops it in reverse."""

    def __init__(self, cfg: Config, passthrough: list[str], log_dir: Path, echo: bool,
                 with_sensing: bool = True, motion_args: list[str] | None = None, sim_args: list[str] | None = None) -> None:
        self.cfg, self.log_dir, self.echo = cfg, log_dir, echo
        py = sys.executable
        self.children: list[Child] = []
        if cfg.can.interface == "remote":
            self.children.append(Child("canbus", [py, "-m", "common.can.bridge", *passthrough], log_dir / "canbus.log"))
        self.children.append(Child("motion", [py, "-m", "motion_cpu.main", *passthrough, *(motion_args or [])], log_dir / "motion.log"))
        self.children.append(Child("sim", [py, "-m", "sim.main", *passthrough, *(sim_args or [])], log_dir / "sim.log"))
        if with_sensing:
            self.children.append(Child("sensing", [py, "-m", "sensing_cpu.main", *passthrough], log_dir / "sensing.log"))

    def start(self, say) -> None:
        """Start each child and wait until it is really up; raise StartupError saying which failed."""
        keys = KeySpace(self.cfg.zenoh.prefix)
        started: list[Child] = []
        for child in self.children:
            if child.name == "canbus" and _port_open(self.cfg.can.bridge_host, self.cfg.can.bridge_port):
                raise StartupError(f"port {self.cfg.can.bridge_host}:{self.cfg.can.bridge_port} is taken: is another "
                                   f"hubot running? (or choose --set can.bridge_port=N)")
            child.start(self.echo)
            started.append(child)
            if child.name == "canbus":
                ok = _wait(lambda: _port_open(self.cfg.can.bridge_host, self.cfg.can.bridge_port), 15.0, started)
            elif child.name == "motion":
                host, port = self.cfg.zenoh.entry.split("/", 1)[1].rsplit(":", 1)
                ok = _wait(lambda: _port_open(host, int(port)), 20.0, started)
            else:
                ok = True
            if not ok:
                raise StartupError(f"{child.name} did not come up in time; see {child.log_path}")
            say(f"started {child.name} (pid {child.proc.pid})")
        session = open_session(self.cfg.zenoh)
        try:
            wanted = {c.name for c in self.children if c.name != "canbus"}
            alive: set[str] = set()

            def all_alive() -> bool:
                alive.update(alive_processes(session, keys.alive_all, timeout_s=0.5))
                return wanted <= alive
            if not _wait(all_alive, 60.0, started, step_s=0.3):
                missing = ", ".join(sorted(wanted - alive))
                raise StartupError(f"no liveliness from {missing} within 60 s; see the logs in {self.log_dir}")
        finally:
            session.close()

    def watch(self, stop: threading.Event) -> Child | None:
        """Block until ``stop`` is set (returns None) or a child exits (returns it)."""
        while not stop.wait(0.2):
            for c in self.children:
                if c.exit_code() is not None:
                    return c
        return None

    def stop(self) -> dict[str, int | None]:
        """SIGINT every child in reverse order, wait, SIGKILL stragglers; return the exit codes."""
        for c in reversed(self.children):
            c.stop()
        end = time.monotonic() + STOP_TIMEOUT_S
        for c in reversed(self.children):
            if c.proc is None:
                continue
            try:
                c.proc.wait(timeout=max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                c.proc.kill()
                c.proc.wait(timeout=5.0)
        return {c.name: c.exit_code() for c in self.children}
