"""The systemd notify protocol (sd_notify(3)): READY=1, WATCHDOG=1, STOPPING=1 as datagrams to $NOTIFY_SOCKET.

Without ``NOTIFY_SOCKET`` every call is a no-op, so a process runs the same by hand, under
systemd (``Type=notify``) and under ``hubot up``, which listens on a socket of its own.
"""
from __future__ import annotations

import logging
import os
import socket
from typing import Mapping

log = logging.getLogger(__name__)


def _address(raw: str) -> str | bytes:
    """A socket path, or an abstract-namespace name (``@name``) as bytes with a leading NUL."""
    return b"\0" + raw[1:].encode() if raw.startswith("@") else raw


class Notifier:
    """One process's link to its service manager; ``watchdog_s`` is the manager's deadline (None: no watchdog)."""

    def __init__(self, environ: Mapping[str, str] | None = None) -> None:
        env = os.environ if environ is None else environ
        self.address = env.get("NOTIFY_SOCKET") or None
        self.watchdog_s: float | None = None
        usec, pid = env.get("WATCHDOG_USEC", ""), env.get("WATCHDOG_PID", "")
        if usec.isdigit() and int(usec) > 0 and (not pid or pid == str(os.getpid())):
            self.watchdog_s = int(usec) / 1e6
        self.errors = 0
        self._sock: socket.socket | None = None

    @property
    def enabled(self) -> bool:
        return self.address is not None

    def send(self, *fields: str) -> bool:
        """Send ``KEY=VALUE`` lines as one datagram; False when there is no manager or it is gone."""
        if self.address is None:
            return False
        try:
            if self._sock is None:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            self._sock.sendto("\n".join(fields).encode(), _address(self.address))
            return True
        except OSError as err:  # the manager went away; the process keeps running
            self.errors += 1
            if self.errors in (1, 100):
                log.warning("cannot notify the service manager at %s: %s", self.address, err)
            return False

    def ready(self, status: str = "") -> bool:
        extra = [f"STATUS={status}"] if status else []
        return self.send("READY=1", *extra, f"MAINPID={os.getpid()}")

    def watchdog(self) -> bool:
        return self.send("WATCHDOG=1")

    def stopping(self) -> bool:
        return self.send("STOPPING=1")

    def status(self, text: str) -> bool:
        return self.send(f"STATUS={text}")

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
