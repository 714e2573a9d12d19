"""A whole test stack of real processes on its own loopback ports: CAN bridge, motion, sim."""
from __future__ import annotations

import bisect
import gc
import json
import threading
import time
from pathlib import Path
from typing import Callable

import can

from common.can import protocol as proto
from common.config import load_config
from common.errors import CanFrameError
from common.keys import KeySpace
from common.zenoh_session import get_one, open_session
from helpers import Proc, free_port, stack_flags, wait_for


class BusMonitor:
    """A CAN client on the bridge recording every frame with its arrival time.

    The record grows by thousands of frames a second. Each batch is frozen out of the garbage
    collector's sweeps: a full sweep over them held this process for ~100 ms, which read as a
    gap in the bus's command stream.
    """

    #: Frames received between two ``gc.freeze()`` calls.
    FREEZE_EVERY = 1000

    def __init__(self, url: str, token_file: str) -> None:
        from common.can.remote import TokenRemoteBus, read_token
        self.bus = TokenRemoteBus(url, read_token(token_file))  # the bridge's token
        self.frames: list[tuple[float, can.Message]] = []
        self._arrived = threading.Condition()  # guards ``frames``; notified on every frame
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self):
        while not self._stop.is_set():
            m = self.bus.recv(0.05)
            if m is not None:
                with self._arrived:
                    self.frames.append((time.monotonic(), m))
                    if len(self.frames) % self.FREEZE_EVERY == 0:
                        gc.freeze()
                    self._arrived.notify_all()

    def snapshot(self, since_s: float = 0.0) -> list[tuple[float, can.Message]]:
        """The frames received at or after ``since_s``; only those are copied, so polling stays cheap.

        A poll that copied the whole record (thousands of frames a second) held the lock and the
        interpreter long enough to delay this monitor's own receive thread by milliseconds.
        """
        with self._arrived:
            return self.frames[self._index(since_s):]

    def _index(self, since_s: float) -> int:
        return bisect.bisect_left(self.frames, since_s, key=lambda f: f[0])

    def decoded(self, since_s: float = 0.0):
        """(time, frame) for every frame since ``since_s``; a frame that does not decode raises."""
        return [(t, proto.decode(m)) for t, m in self.snapshot(since_s)]

    def wait_first(self, match: Callable[[float, proto.Frame], bool], since_s: float, timeout_s: float,
                   what: str, raw: bool = False) -> float:
        """The arrival time of the first frame since ``since_s`` that ``match(t, frame)`` accepts.

        Waits on arrivals, not by polling: each frame is decoded and matched once, in order, so the
        wait never holds up this monitor's receive thread. AssertionError naming ``what`` at the deadline.
        ``raw``: ``match`` gets the ``can.Message`` undecoded (CANopen frames are not in the DBC).
        """
        deadline = time.monotonic() + timeout_s
        with self._arrived:
            i = self._index(since_s)
        while True:
            with self._arrived:
                while i >= len(self.frames) and time.monotonic() < deadline:
                    self._arrived.wait(deadline - time.monotonic())
                batch = self.frames[i:]
            i += len(batch)
            for t, m in batch:
                if match(t, m if raw else proto.decode(m)):
                    return t
            if time.monotonic() >= deadline:  # nothing came, or nothing that matched
                raise AssertionError(f"timed out after {timeout_s} s waiting for {what} on the bus")

    def close(self):
        self._stop.set()
        self._t.join(2)
        self.bus.shutdown()
        gc.unfreeze()  # the record, and whatever else the freezes caught, can be collected again


class Stack:
    """canbus + motion + sim (+ sensing) as real subprocesses, plus a Zenoh session and a bus monitor for the test."""

    def __init__(self, tmp: Path, motion_args: list[str] | None = None, extra: list[str] | None = None,
                 camera: bool = False) -> None:
        self.zenoh_port, self.bridge_port = free_port(), free_port()
        self.flags = stack_flags(self.zenoh_port, self.bridge_port, tmp) + list(extra or [])
        self.cfg = load_config(overrides=[f'zenoh.entry="tcp/127.0.0.1:{self.zenoh_port}"',
                                          f"can.bridge_port={self.bridge_port}",
                                          f'can.channel="ws://127.0.0.1:{self.bridge_port}/"'], environ={})
        self.keys = KeySpace(self.cfg.zenoh.prefix)
        self.procs: dict[str, Proc] = {}
        self.session = None
        self.monitor = None
        try:
            self.procs["canbus"] = Proc("canbus", ["-m", "common.can.bridge", *self.flags])
            self.procs["canbus"].wait_line("serving", 30)
            self.procs["motion"] = Proc("motion", ["-m", "motion_cpu.main", *self.flags, *(motion_args or [])])
            self.procs["motion"].wait_line("hubot-motion: up", 30)
            self.procs["sim"] = Proc("sim", ["-m", "sim.main", *self.flags, *([] if camera else ["--no-camera"])])
            self.procs["sim"].wait_line("hubot-sim: up", 60)
            if camera:
                self.procs["sensing"] = Proc("sensing", ["-m", "sensing_cpu.main", *self.flags])
                self.procs["sensing"].wait_line("hubot-sensing: up", 60)
            self.session = open_session(self.cfg.zenoh)
            token_file = str(tmp / "canbus.token")
            self.monitor = BusMonitor(f"ws://127.0.0.1:{self.bridge_port}/", token_file)
            wait_for(lambda: self.state("sim") is not None, 30, "the sim state queryable")
        except BaseException:
            self.close()
            raise

    def state(self, process: str) -> dict | None:
        key = {"motion": self.keys.motion_state, "sim": self.keys.sim_state}[process]
        payload = get_one(self.session, key, timeout_s=2.0)
        return None if payload is None else json.loads(payload)

    def close(self) -> dict[str, int]:
        codes = {}
        if self.monitor is not None:
            self.monitor.close()
        if self.session is not None:
            self.session.close()
        for name in ("sensing", "sim", "motion", "canbus"):
            p = self.procs.get(name)
            if p is not None:
                if p.proc.poll() is None:
                    codes[name] = p.interrupt()
                else:
                    codes[name] = p.proc.returncode
        return codes


def invalid_frames(n: int, seed: int) -> list[can.Message]:
    """``n`` random frames that the DBC rejects (wrong length, unknown ID, extended, bad state)."""
    import random
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        fid = rng.choice([rng.randrange(0x800), proto.COMMAND_BASE + rng.randrange(1, 13), 0x001,
                          proto.STATE_BASE + rng.randrange(1, 13)])
        m = can.Message(arbitration_id=fid, data=bytes(rng.randrange(256) for _ in range(rng.randrange(9))),
                        is_extended_id=rng.random() < 0.1)
        try:
            proto.decode(m)
        except CanFrameError:
            out.append(m)
    return out
