"""``hubot up``: start the CAN bridge, motion, sim and sensing as child processes and supervise them.

Like systemd's ``Restart=on-failure``: a child that crashes, or hangs (no WATCHDOG=1 from its
main loop, or for one that sends none its liveliness token gone, for a configured time), is
killed and restarted with a doubling delay; the others keep running. One over its start limit,
or one that exits 2 (a clear error of ours that a restart cannot fix), stops the stack.
Children run in their own sessions, so a terminal Ctrl-C reaches only the supervisor, which
stops them in reverse dependency order (the bridge last). On Linux each child also gets
SIGTERM if the supervisor itself dies (``kill -9``), so none is orphaned.
"""
from __future__ import annotations

import shutil
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable

import zenoh

from common.cli.child import Child, NotifyInbox
from common.config import Config
from common.errors import HubotError
from common.keys import KeySpace
from common.zenoh_session import open_session

STOP_TIMEOUT_S = 8.0
#: Exit code of a clear error we raised on purpose (common.cli.flags.die): not restarted.
EXIT_CLEAR_ERROR = 2


class StartupError(HubotError):
    """A child process failed to start or came up broken."""


def _port_open(host: str, port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex((host, port)) == 0


def _wait(predicate, deadline_s: float, children: list[Child], step_s: float = 0.05) -> bool:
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


def _own_users(cfg: Config) -> Callable[[str], list[str]]:
    """With per-user credentials (``zenoh.password_file`` naming ``{user}``), each child signs in as itself.

    ``hubot up`` runs as the operator (or a viewer); motion, sim and sensing are the users the shipped
    access control names, so each gets ``--set zenoh.user=<its name>`` after the person's flags.
    """
    if "{user}" not in cfg.zenoh.password_file:
        return lambda name: []
    return lambda name: ["--set", f'zenoh.user="{name}"']


class Supervisor:
    """Starts the stack in dependency order, restarts what fails, and stops it in reverse."""

    def __init__(self, cfg: Config, passthrough: list[str], log_dir: Path, echo: bool,
                 with_sensing: bool = True, motion_args: list[str] | None = None, sim_args: list[str] | None = None) -> None:
        self.cfg, self.log_dir, self.echo = cfg, log_dir, echo
        self.sup = cfg.supervise
        self.keys = KeySpace(cfg.zenoh.prefix)
        self.say: Callable[[str], None] = lambda line: print(f"hubot up: {line}", flush=True)
        py = sys.executable
        who = _own_users(cfg)
        bus = ("canbus",) if cfg.can.interface == "remote" else ()
        self.children: list[Child] = []
        if bus:
            self.children.append(Child("canbus", [py, "-m", "common.can.bridge", *passthrough], log_dir / "canbus.log",
                                       zenoh=False))
        self.children.append(Child("motion", [py, "-m", "motion_cpu.main", *passthrough, *who("motion"), *(motion_args or [])],
                                   log_dir / "motion.log", requires=bus))
        self.children.append(Child("sim", [py, "-m", "sim.main", *passthrough, *who("sim"), *(sim_args or [])], log_dir / "sim.log",
                                   requires=bus))
        if with_sensing:
            self.children.append(Child("sensing", [py, "-m", "sensing_cpu.main", *passthrough, *who("sensing")], log_dir / "sensing.log"))
        self._notify_dir = Path(tempfile.mkdtemp(prefix="hubot-up-"))
        for c in self.children:
            c.notify = NotifyInbox(self._notify_dir / f"{c.name}.sock")
        self.session: zenoh.Session | None = None
        self._alive: set[str] = set()
        self._alive_lock = threading.Lock()

    # -- start-up ----------------------------------------------------------------------------------
    def start(self, say: Callable[[str], None] | None = None) -> None:
        """Start each child and wait until it is really up (READY=1); raise StartupError saying which failed."""
        if say is not None:
            self.say = say
        started: list[Child] = []
        for child in self.children:
            if child.name == "canbus" and _port_open(self.cfg.can.bridge_host, self.cfg.can.bridge_port):
                raise StartupError(f"port {self.cfg.can.bridge_host}:{self.cfg.can.bridge_port} is taken: is another "
                                   f"hubot running? (or choose --set can.bridge_port=N)")
            child.start(self.echo, self.sup.watchdog_s)
            started.append(child)
            if not _wait(child.ready, self.sup.ready_timeout_s, started):
                raise StartupError(f"{child.name} did not come up in {self.sup.ready_timeout_s:.0f} s; see {child.log_path}")
            child.state = "running"
            self.say(f"started {child.name} (pid {child.pid})")
        self.session = open_session(self.cfg.zenoh)
        self._liveliness = self.session.liveliness().declare_subscriber(self.keys.alive_all, self._on_liveliness,
                                                                         history=True)
        wanted = {c.name for c in self.children if c.zenoh}
        if not _wait(lambda: wanted <= self.alive(), 60.0, started, step_s=0.2):
            missing = ", ".join(sorted(wanted - self.alive()))
            raise StartupError(f"no liveliness from {missing} within 60 s; see the logs in {self.log_dir}")

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        name = self.keys.process_of(str(sample.key_expr))
        with self._alive_lock:
            (self._alive.add if sample.kind == zenoh.SampleKind.PUT else self._alive.discard)(name)

    def alive(self) -> set[str]:
        with self._alive_lock:
            return set(self._alive)

    # -- supervision -------------------------------------------------------------------------------
    def watch(self, stop: threading.Event) -> Child | None:
        """Supervise until ``stop`` is set (returns None) or a child cannot be kept running (returns it)."""
        while not stop.wait(0.1):
            now = time.monotonic()
            for c in self.children:
                fatal = self._check(c, now)
                if fatal is not None:
                    return fatal
        return None

    def _check(self, c: Child, now: float) -> Child | None:
        """One supervision step for one child; return it when the stack must stop."""
        if c.state == "waiting":
            needs = [d for d in self.children if d.name in c.requires]
            if now >= c.next_start_s and all(d.state == "running" for d in needs):
                c.start(self.echo, self.sup.watchdog_s)
                self.say(f"restarting {c.name} (pid {c.pid})")
            return None
        if c.state not in ("starting", "running"):
            return None
        code = c.exit_code()
        if code is not None:
            if code == 0:
                c.state = "stopped"
                self.say(f"{c.name} exited cleanly (code 0); not restarted")
                return None
            c.reason = f"exited with code {code}"
            if code == EXIT_CLEAR_ERROR:
                c.state = "failed"
                return c
            return self._failed(c, now)
        if c.state == "starting":
            if c.ready():
                c.state = "running"
                self.say(f"{c.name} is up again (pid {c.pid})")
            elif now - c.started_s > self.sup.ready_timeout_s:
                c.reason = f"did not say READY=1 within {self.sup.ready_timeout_s:.0f} s"
                c.kill()
                return self._failed(c, now)
            return None
        silent = c.silent_for_s(now)
        if silent is not None:
            if silent > self.sup.watchdog_s:
                c.reason = f"hung: no heartbeat for {silent:.1f} s"
                c.kill()
                return self._failed(c, now)
            return None
        if c.zenoh:  # no heartbeat from this one: judge it by its liveliness token
            if c.name in self.alive():
                c.absent_since_s = None
            elif c.absent_since_s is None:
                c.absent_since_s = now
            elif now - c.absent_since_s > self.sup.liveliness_timeout_s:
                c.reason = f"hung: liveliness lost for {now - c.absent_since_s:.1f} s"
                c.kill()
                return self._failed(c, now)
        return None

    def _failed(self, c: Child, now: float) -> Child | None:
        """Schedule a restart with backoff, or return the child when it is over its start limit."""
        window = self.sup.start_limit_interval_s
        while c.restarts and now - c.restarts[0] > window:
            c.restarts.popleft()
        if len(c.restarts) >= self.sup.start_limit_burst:
            c.state = "failed"
            c.reason += f" ({len(c.restarts)} restarts in {window:.0f} s: over its start limit)"
            return c
        c.restarts.append(now)
        delay = min(self.sup.restart_delay_max_s, self.sup.restart_delay_s * 2 ** (len(c.restarts) - 1))
        c.state, c.next_start_s = "waiting", now + delay
        self.say(f"{c.name} {c.reason}; restart {len(c.restarts)} of {self.sup.start_limit_burst} "
                 f"in {window:.0f} s, in {delay:.1f} s")
        for d in self.children:  # what needs it cannot survive without it (their bus connection is gone)
            if c.name in d.requires and d.state in ("starting", "running"):
                self.say(f"restarting {d.name} with {c.name}, which it requires")
                d.stop()
                d.wait_or_kill(STOP_TIMEOUT_S)
                d.state, d.next_start_s = "waiting", now + delay + 0.5
        return None

    # -- shutdown ----------------------------------------------------------------------------------
    def stop(self) -> dict[str, int | None]:
        """Stop the children in reverse order, each tier before what it requires; SIGKILL stragglers."""
        if self.session is not None:
            self.session.close()
            self.session = None
        needed = {r for c in self.children for r in c.requires}
        for tier in ([c for c in self.children if c.name not in needed], [c for c in self.children if c.name in needed]):
            end = time.monotonic() + STOP_TIMEOUT_S
            for c in reversed(tier):
                c.stop()
            for c in reversed(tier):
                c.wait_or_kill(end - time.monotonic())
        for c in self.children:
            if c.notify is not None:
                c.notify.close()
        shutil.rmtree(self._notify_dir, ignore_errors=True)
        return {c.name: c.exit_code() for c in self.children}
