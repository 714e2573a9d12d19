"""``hubot-canbus``: the python-can-remote server for machines without SocketCAN.

It serves one bus (a virtual channel by default) over a WebSocket on 127.0.0.1:54701, so
the sim and the motion process, separate OS processes, share it. Where SocketCAN exists
(vcan0, can0) this is not needed.
"""
from __future__ import annotations

import argparse
import contextlib
import errno
import logging
import socket
import sys
import threading

from common.cli.flags import add_common_flags
from common.cli.process import load_or_die, run_process
from common.config import Config
from common.config.network import CanConfig
from common.errors import BusError

log = logging.getLogger("hubot.canbus")


def check_port_free(host: str, port: int) -> None:
    """Raise BusError naming the port when something already listens there."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError as err:
            if err.errno == errno.EADDRINUSE:
                raise BusError(f"port {host}:{port} is already in use: is another hubot-canbus running? "
                               f"(choose another with --set can.bridge_port=N)") from None
            raise BusError(f"cannot bind {host}:{port}: {err}") from None


class Bridge:
    """A python-can-remote server on a thread; ``close()`` stops it."""

    def __init__(self, cfg: CanConfig) -> None:
        from can_remote.server import RemoteServer  # imported here: only this process needs it

        check_port_free(cfg.bridge_host, cfg.bridge_port)
        logging.getLogger("can_remote").setLevel(logging.WARNING)
        self.server = RemoteServer(host=cfg.bridge_host, port=cfg.bridge_port,
                                   interface=cfg.bridge_interface, channel=cfg.bridge_channel)
        self.url = f"ws://{cfg.bridge_host}:{self.server.server_port}/"
        self._thread = threading.Thread(target=self.server.serve_forever, kwargs={"poll_interval": 0.2},
                                        name="can-bridge", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()
        self._thread.join(timeout=2.0)


class BridgeApp:
    """The bridge as a process: serve until stopped."""

    def __init__(self, cfg: Config, stop: threading.Event, stack: contextlib.ExitStack) -> None:
        self.stop = stop
        self.bridge = Bridge(cfg.can)
        stack.callback(self.bridge.close)
        self.banner = f"serving {cfg.can.bridge_interface}:{cfg.can.bridge_channel} at {self.bridge.url}"

    def run(self) -> None:
        print(f"hubot-canbus: {self.banner}", flush=True)
        self.stop.wait()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hubot-canbus", description=__doc__.splitlines()[0])
    add_common_flags(parser)
    cfg = load_or_die(parser.parse_args(argv))
    return run_process("canbus", cfg, BridgeApp)


if __name__ == "__main__":
    sys.exit(main())
