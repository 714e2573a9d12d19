"""The shared body of every process's ``main``: config errors, signals, ExitStack, banner, readiness.

Readiness and liveness follow systemd's notify protocol (``common/sd_notify.py``): READY=1
once the app's constructor has returned (session, bus and subscriptions open), then
WATCHDOG=1 from the app's own loop through :func:`beat`, only while it says it is healthy.
"""
from __future__ import annotations

import argparse
import contextlib
import faulthandler
import gc
import logging
import signal
import threading
import time
from typing import Callable, Protocol

from common.cli.flags import config_from, die
from common.config import Config
from common.errors import HubotError
from common.lifecycle import ShutdownSignal, setup_logging
from common.sd_notify import Notifier


class App(Protocol):
    def run(self) -> None: ...


#: Builds a process's app; it registers what it opens on the ExitStack and ends ``run`` when stop is set.
AppFactory = Callable[[Config, threading.Event, contextlib.ExitStack], App]

#: Beats per watchdog deadline: a loop that beats on time is never within 4x its period of the deadline.
BEATS_PER_DEADLINE = 4


class Health:
    """The main loop's heartbeat to the service manager: WATCHDOG=1 at most every deadline/4, only when healthy."""

    def __init__(self, notifier: Notifier, clock: Callable[[], float] = time.monotonic) -> None:
        self.notifier, self.clock = notifier, clock
        self.period_s = notifier.watchdog_s / BEATS_PER_DEADLINE if notifier.watchdog_s else None
        self.healthy = True
        self.beats = 0
        self._last_s = -float("inf")
        self._lock = threading.Lock()

    def beat(self, healthy: bool = True) -> None:
        """Call from the main loop each iteration; an unhealthy loop sends nothing, so the manager restarts it."""
        if self.period_s is None:
            return
        with self._lock:
            if healthy != self.healthy:
                self.healthy = healthy
                logging.getLogger("hubot.health").warning("main loop %s", "healthy again" if healthy else
                                                          "unhealthy: the watchdog is no longer fed")
            now = self.clock()
            if not healthy or now - self._last_s < self.period_s:
                return
            self._last_s = now
        if self.notifier.watchdog():
            self.beats += 1


_notifier = Notifier()
_health = Health(_notifier)


def beat(healthy: bool = True) -> None:
    """Feed this process's watchdog from its main loop (a no-op when no service manager watches it)."""
    _health.beat(healthy)


def load_or_die(args: argparse.Namespace, extra: list[str] | None = None) -> Config:
    """Set up logging and load the config; a bad value prints one line and exits 2."""
    setup_logging(args.log_level)
    try:
        return config_from(args, extra)
    except HubotError as err:
        die(err)


def run_process(name: str, cfg: Config, factory: AppFactory, banner: str = "") -> int:
    """Install the signal handler, build the app inside an ExitStack, print ``hubot-NAME: up``, notify READY=1, run.

    A full garbage-collector sweep holds the interpreter; over everything start-up built it took
    12 ms in motion, long enough to delay an e-stop. Those objects are frozen out of later sweeps.
    """
    stop = ShutdownSignal()
    # `kill -USR1 PID` prints every thread's stack to stderr (the journal): a process that hangs says where.
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    with contextlib.ExitStack() as stack:
        try:
            app = factory(cfg, stop.event, stack)
        except HubotError as err:
            _notifier.status(f"failed: {err}")
            die(err)
        gc.freeze()  # start-up's objects (modules, config, models) leave the collector's sweeps: shorter pauses
        print(f"hubot-{name}: up{', ' + banner if banner else ''}", flush=True)
        _notifier.ready(f"up{', ' + banner if banner else ''}")
        try:
            app.run()
        finally:
            gc.unfreeze()  # collectable again for the shutdown (native bindings report what is never freed)
        _notifier.stopping()
    logging.getLogger(f"hubot.{name}").info("stopped")
    return 0
