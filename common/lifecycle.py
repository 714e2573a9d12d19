"""Process lifecycle: SIGINT/SIGTERM handled once (sets an event), a second signal forces exit."""
from __future__ import annotations

import logging
import os
import signal
import threading

log = logging.getLogger(__name__)


class ShutdownSignal:
    """Install once per process; ``event`` is set on the first SIGINT/SIGTERM, the second exits at once."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self._count = 0
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum: int, _frame: object) -> None:
        self._count += 1
        if self._count == 1:
            log.info("%s received: shutting down (send again to force)", signal.Signals(signum).name)
            self.event.set()
        else:
            log.warning("second signal: forcing exit")
            os._exit(128 + signum)

    def wait(self, timeout_s: float | None = None) -> bool:
        return self.event.wait(timeout_s)


def setup_logging(level: str = "INFO") -> None:
    """One log format for every process: time, process, level, message."""
    logging.basicConfig(
        level=getattr(logging, level.upper(), logging.INFO),
        format="%(asctime)s %(processName)s[%(process)d] %(name)s %(levelname)s: %(message)s",
    )
