"""Helpers for real-process tests: ports, processes, waiting on conditions with deadlines."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parent.parent


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def children_of(pid: int) -> list[int]:
    """PIDs whose parent is ``pid`` (from /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(entry))
    return out


def wait_for(predicate: Callable[[], object], timeout_s: float, what: str, step_s: float = 0.05):
    """Poll until ``predicate()`` is truthy; fail with ``what`` after the deadline."""
    end = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(step_s)


class Proc:
    """A real subprocess of this project with its output captured line by line."""

    def __init__(self, name: str, args: list[str], env: dict | None = None) -> None:
        self.name = name
        self.lines: deque[str] = deque(maxlen=400)
        full_env = dict(os.environ, PYTHONUNBUFFERED="1", **(env or {}))
        self.proc = subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, text=True, cwd=REPO, env=full_env)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())

    @property
    def output(self) -> str:
        return "\n".join(self.lines)

    def wait_line(self, needle: str, timeout_s: float = 30.0) -> str:
        def found():
            if self.proc.poll() is not None and not any(needle in l for l in self.lines):
                raise AssertionError(f"{self.name} exited ({self.proc.returncode}) before printing {needle!r}:\n{self.output}")
            return next((l for l in list(self.lines) if needle in l), None)
        return wait_for(found, timeout_s, f"{self.name} to print {needle!r}")

    def interrupt(self, timeout_s: float = 15.0) -> int:
        """SIGINT, then wait; a process that ignores it is killed and the test fails."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self._dump_threads()
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"{self.name} did not exit within {timeout_s} s of SIGINT:\n{self.output}")

    def _dump_threads(self, timeout_s: float = 3.0) -> None:
        """Ask a hung process for every thread's stack (SIGUSR1, ``run_process``) so the failure says where it hung."""
        def dumps() -> int:
            return sum("most recent call first" in line for line in list(self.lines))
        before = dumps()
        self.proc.send_signal(signal.SIGUSR1)
        try:
            wait_for(lambda: dumps() > before, timeout_s, f"{self.name}'s thread dump")
        except AssertionError:
            pass  # no dump (not built by run_process): the failure below still says it did not stop

    def kill9(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=10)

    def ensure_dead(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)


def stack_flags(zenoh_port: int, bridge_port: int, data_dir: Path | None = None) -> list[str]:
    """Config flags putting a whole test stack on its own loopback ports."""
    flags = ["--connect", f"tcp/127.0.0.1:{zenoh_port}", "--can-interface", "remote",
             "--can-channel", f"ws://127.0.0.1:{bridge_port}/", "--set", f"can.bridge_port={bridge_port}"]
    if data_dir is not None:
        # The stack's own bridge token, so stacks running side by side never share (or remove) one.
        flags += ["--set", f'motion.data_dir="{data_dir}"', "--set", f'can.bridge_token_file="{data_dir}/canbus.token"']
    return flags
