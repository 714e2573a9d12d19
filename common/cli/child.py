"""One child of ``hubot up``: its process, log, notify socket (READY=1, WATCHDOG=1) and restart record."""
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

PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM it if the supervisor dies, even by ``kill -9`` (Linux)."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class NotifyInbox:
    """The service-manager end of the notify protocol for one child: a datagram socket and what it last said."""

    def __init__(self, path: Path) -> None:
        path.unlink(missing_ok=True)
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
        self.sock.bind(str(path))
        self.sock.settimeout(0.2)
        self.lock = threading.Lock()
        self.ready_s: float | None = None
        self.last_beat_s: float | None = None
        self.beats = 0
        self._open = True
        threading.Thread(target=self._read, name=f"notify-{path.stem}", daemon=True).start()

    def reset(self) -> None:
        """Forget what the previous process said (called before each start)."""
        with self.lock:
            self.ready_s = self.last_beat_s = None
            self.beats = 0

    def _read(self) -> None:
        while self._open:
            try:
                data = self.sock.recv(4096)
            except socket.timeout:
                continue
            except OSError:
                return
            now = time.monotonic()
            lines = data.decode(errors="replace").splitlines()
            with self.lock:
                if "READY=1" in lines:
                    self.ready_s = now
                if "WATCHDOG=1" in lines:
                    self.last_beat_s = now
                    self.beats += 1

    def close(self) -> None:
        self._open = False
        self.sock.close()
        self.path.unlink(missing_ok=True)


@dataclass
class Child:
    """One supervised process, its log file, the tail of its output and its restarts."""

    name: str
    argv: list[str]
    log_path: Path
    #: Children this one needs running (restarted with it): the CAN bridge for motion and sim.
    requires: tuple[str, ...] = ()
    #: Whether it announces itself with a liveliness token hubot/alive/<name>.
    zenoh: bool = True
    proc: subprocess.Popen | None = None
    notify: NotifyInbox | None = None
    tail: collections.deque = field(default_factory=lambda: collections.deque(maxlen=15))
    restarts: collections.deque = field(default_factory=collections.deque)
    #: starting (until READY=1), running, waiting (backoff), stopped (exited 0), failed.
    state: str = "stopped"
    started_s: float = 0.0
    next_start_s: float = 0.0
    reason: str = ""
    absent_since_s: float | None = None

    def start(self, echo: bool, watchdog_s: float) -> None:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        if self.notify is not None:
            self.notify.reset()
            env.update(NOTIFY_SOCKET=str(self.notify.path), WATCHDOG_USEC=str(int(watchdog_s * 1e6)))
            env.pop("WATCHDOG_PID", None)
        self.proc = subprocess.Popen(self.argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                     start_new_session=True, env=env, text=True, bufsize=1,
                                     preexec_fn=_die_with_parent)
        self.state, self.started_s, self.absent_since_s = "starting", time.monotonic(), None
        threading.Thread(target=self._pump, args=(self.proc, echo), name=f"log-{self.name}", daemon=True).start()

    def _pump(self, proc: subprocess.Popen, echo: bool) -> None:
        assert proc.stdout is not None
        with self.log_path.open("a", encoding="utf-8") as log:
            for line in proc.stdout:
                log.write(line)
                log.flush()
                self.tail.append(line.rstrip())
                if echo:
                    print(f"[{self.name}] {line.rstrip()}", flush=True)

    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    def exit_code(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def ready(self) -> bool:
        return self.notify is not None and self.notify.ready_s is not None

    def silent_for_s(self, now: float) -> float | None:
        """Seconds since the last heartbeat; None when this process never sent one (it is watched otherwise)."""
        if self.notify is None or self.notify.last_beat_s is None:
            return None
        return now - self.notify.last_beat_s

    def stop(self) -> None:
        """One SIGINT (and SIGCONT, so a stopped process can act on it); the caller waits and escalates."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            self.proc.send_signal(signal.SIGCONT)

    def kill(self) -> None:
        """SIGKILL: the only signal a hung (or SIGSTOPped) process obeys."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10.0)

    def wait_or_kill(self, timeout_s: float) -> int | None:
        if self.proc is None:
            return None
        try:
            return self.proc.wait(timeout=max(0.1, timeout_s))
        except subprocess.TimeoutExpired:
            self.kill()
            return self.proc.returncode

    def describe_failure(self) -> str:
        lines = "\n".join(f"    {line}" for line in self.tail) or "    (no output)"
        why = self.reason or f"exited with code {self.exit_code()}"
        return f"{self.name} {why}; its last output ({self.log_path}):\n{lines}"
