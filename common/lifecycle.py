"""Process lifecycle: SIGINT/SIGTERM handled once (sets an event), a second signal forces exit."""
from __future__ import annotations

import logging
import os
import signal
import threading

log = logging.getLogger(__name__)


class ShutdownSignal:
    """Install once per process; ``event`` is set on the first SIGINT/SIGTERM, the second exits at once.

    The handler takes no lock: it only writes the signal's number to a pipe, and a watcher thread
    sets the event. ``Event.set()`` inside a handler deadlocks when the signal lands while the main
    thread is inside ``Event.wait()`` on the same event (both hold its condition's lock).
    """

    def __init__(self) -> None:
        self.event = threading.Event()
        self._count = 0
        self._read_fd, self._write_fd = os.pipe()
        threading.Thread(target=self._watch, name="shutdown-signal", daemon=True).start()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum: int, _frame: object) -> None:
        self._count += 1
        if self._count == 1:
            os.write(self._write_fd, bytes([signum]))
        else:
            os.write(2, b"second signal: forcing exit\n")
            os._exit(128 + signum)

    def _watch(self) -> None:
        data = os.read(self._read_fd, 1)
        if data:
            log.info("%s received: shutting down (send again to force)", signal.Signals(data[0]).name)
        self.event.set()

    def wait(self, timeout_s: float | None = None) -> bool:
        return self.event.wait(timeout_s)


def setup_logging(level: str = "INFO") -> None:
    """One log format for every process: time, process, level, message."""
    logging.basicConfig(
        level=getattr(logging, level.upper(), logging.INFO),
        format="%(asctime)s %(processName)s[%(process)d] %(name)s %(levelname)s: %(message)s",
    )
