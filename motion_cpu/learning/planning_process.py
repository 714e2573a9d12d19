"""A child process that plans background trials, so their SSGA-2 and timing run off the motion process's GIL.

Measured here (``bench/bench_repetition.py``, last table): refinements planning in a thread of the
process made a 100 Hz loop beside it late by 8-15 ms at p99 and 4x at the median, although the
motion process switches the GIL every 0.2 ms: SSGA-2's numpy batches and TOPP-RA hold it in long
calls. In a process of its own, at a lower CPU priority, the loop's median is as without it; what
is left at p99 is the cores' contention.

``PlanningProcess.run(fn, *args)`` calls a module-level function in the child and returns its
result. The child (``python -m motion_cpu.learning.planning_process NICE``) is started on the
first call, lives until ``close()``, and reads and writes length-prefixed pickles on its own pipes
(nothing else talks to it). Stopping it is closing its input; one that does not end is killed
after a deadline.
"""
from __future__ import annotations

import logging
import os
import pickle
import struct
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any, BinaryIO, Callable

from common.errors import HubotError

log = logging.getLogger(__name__)

_HEADER = struct.Struct("!Q")
#: How much nicer than the motion process the child runs.
PLANNING_NICE = 10
_REPO = Path(__file__).resolve().parents[2]


class PlanningProcessError(HubotError):
    """The planning process could not be started, died, or the call failed in it."""


def _write(out: BinaryIO, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    out.write(_HEADER.pack(len(data)) + data)
    out.flush()


def _read_bytes(inp: BinaryIO) -> bytes:
    head = inp.read(_HEADER.size)
    if len(head) < _HEADER.size:
        raise EOFError("the other end closed")
    (size,) = _HEADER.unpack(head)
    data = inp.read(size)
    if len(data) < size:
        raise EOFError("the other end closed in the middle of a message")
    return data


def _read(inp: BinaryIO) -> Any:
    return pickle.loads(_read_bytes(inp))


class PlanningProcess:
    """One child process for background planning; thread-safe (one call at a time)."""

    def __init__(self, nice: int = PLANNING_NICE) -> None:
        self.nice = nice
        self._proc: subprocess.Popen | None = None
        self._lock = threading.Lock()
        self._closed = False
        self.calls = 0

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    def _start(self) -> subprocess.Popen:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(_REPO), os.environ.get("PYTHONPATH")])))
        try:
            return subprocess.Popen([sys.executable, "-m", "motion_cpu.learning.planning_process", str(self.nice)],
                                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, cwd=str(_REPO))
        except OSError as err:
            raise PlanningProcessError(f"cannot start the planning process: {err}") from err

    def run(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)`` in the child (``fn`` module-level, arguments and result picklable)."""
        with self._lock:
            if self._closed:
                raise PlanningProcessError("the planning process is closed")
            if self._proc is None or self._proc.poll() is not None:
                self._proc = self._start()
            self.calls += 1
            try:
                _write(self._proc.stdin, (fn, args))
                ok, value = _read(self._proc.stdout)
            except (OSError, EOFError, pickle.PickleError) as err:
                self._stop_locked()
                raise PlanningProcessError(f"the planning process failed: {err}") from err
        if not ok:
            raise PlanningProcessError(f"{getattr(fn, '__name__', fn)} failed in the planning process: {value}")
        return value

    def _stop_locked(self, timeout_s: float = 5.0) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            proc.stdin.close()
        except OSError:
            pass
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            log.warning("the planning process (pid %d) did not end within %.0f s: killed", proc.pid, timeout_s)
            proc.kill()
            proc.wait(timeout=timeout_s)
        proc.stdout.close()

    def close(self, timeout_s: float = 5.0) -> None:
        """End the child (idempotent); a call in progress finishes first, within the deadline."""
        acquired = self._lock.acquire(timeout=timeout_s)
        try:
            self._closed = True
            if acquired:
                self._stop_locked(timeout_s)
            elif self._proc is not None:  # a call hangs: kill the child, its reader gets EOF
                self._proc.kill()
        finally:
            if acquired:
                self._lock.release()


def _serve(nice: int) -> int:
    """The child's loop: read (fn, args), answer (True, result) or (False, error text), until the input ends."""
    try:
        os.nice(nice)
    except OSError as err:
        print(f"planning process: runs at the parent's priority ({err})", file=sys.stderr)
    out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # a stray print must not corrupt the replies
    inp = sys.stdin.buffer
    while True:
        try:
            data = _read_bytes(inp)
        except EOFError:
            return 0
        try:
            fn, args = pickle.loads(data)  # a function the child cannot import is the caller's error
            reply = (True, fn(*args))
        except Exception as err:  # the caller raises it; the child serves on
            reply = (False, f"{type(err).__name__}: {err}")
        _write(out, reply)


if __name__ == "__main__":
    sys.exit(_serve(int(sys.argv[1]) if len(sys.argv) > 1 else PLANNING_NICE))
