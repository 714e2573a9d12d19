"""The shared body of every process's ``main``: config errors, signals, ExitStack, banner."""
from __future__ import annotations

import argparse
import contextlib
import logging
import threading
from typing import Callable, Protocol

from common.cli.flags import config_from, die
from common.config import Config
from common.errors import HubotError
from common.lifecycle import ShutdownSignal, setup_logging


class App(Protocol):
    def run(self) -> None: ...


#: Builds a process's app; it registers what it opens on the ExitStack and ends ``run`` when stop is set.
AppFactory = Callable[[Config, threading.Event, contextlib.ExitStack], App]


def load_or_die(args: argparse.Namespace, extra: list[str] | None = None) -> Config:
    """Set up logging and load the config; a bad value prints one line and exits 2."""
    setup_logging(args.log_level)
    try:
        return config_from(args, extra)
    except HubotError as err:
        die(err)


def run_process(name: str, cfg: Config, factory: AppFactory, banner: str = "") -> int:
    """Install the signal handler, build the app inside an ExitStack, print ``hubot-NAME: up``, run."""
    stop = ShutdownSignal()
    with contextlib.ExitStack() as stack:
        try:
            app = factory(cfg, stop.event, stack)
        except HubotError as err:
            die(err)
        print(f"hubot-{name}: up{', ' + banner if banner else ''}", flush=True)
        app.run()
    logging.getLogger(f"hubot.{name}").info("stopped")
    return 0
