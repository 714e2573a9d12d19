"""``hubot-canbus``: the python-can-remote server for machines without SocketCAN, secured.

It serves one bus (a virtual channel by default) over a WebSocket on 127.0.0.1:54701, so
the sim and the motion process, separate OS processes, share it. Only loopback, only
clients presenting the token (can.bridge_token_file), no foreign Origin, no files, no
periodic sends (docs/security.md). Where SocketCAN exists (vcan0, can0) this is not needed.
"""
from __future__ import annotations

import argparse
import contextlib
import errno
import hmac
import ipaddress
import logging
import socket
import sys
import threading

import can
from can_remote.protocol import RemoteProtocolBase
from can_remote.server import ClientRequestHandler, RemoteServer, RemoteServerError, RemoteServerProtocol
from can_remote.websocket import WebSocket, WebsocketClosed, get_accept_key

from common.can.fast_websocket import FastWebSocket, binary_message
from common.cli.flags import add_common_flags
from common.cli.process import beat, load_or_die, run_process
from common.config import Config
from common.config.network import CanConfig
from common.can.remote import AUTH_HEADER, ensure_token
from common.errors import BusError
from common.ratelimit import RateLimitedLog

log = logging.getLogger("hubot.canbus")
#: A client must finish its HTTP request in this long, and send its bus request after the upgrade.
HEADER_TIMEOUT_S = 5.0
REQUEST_TIMEOUT_S = 5.0
#: And both within this long of connecting, however it drips them: the socket's timeout above is per
#: read, so a client sending one header line every 3 s would otherwise hold its thread for ever.
REQUEST_DEADLINE_S = 5.0
#: At most this many WebSocket clients at once (the sim, the motion process, a few tools).
MAX_CLIENTS = 16
#: At most this many frames queued for a client go out in one write (a servo bank's cycle is ~14).
SEND_BATCH = 64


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


def check_loopback(host: str) -> None:
    """Refuse any bind address but a loopback one: the bridge carries the servo bus."""
    try:
        ok = ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        ok = False
    if not ok:
        raise BusError(f"can.bridge_host = {host!r}: hubot-canbus binds a loopback address only (127.0.0.1); "
                       f"reach it from elsewhere through SocketCAN or an SSH tunnel, never the network")


class _Protocol(RemoteServerProtocol):
    """python-can-remote's server side with the server's bus only and no periodic sends (they outlive clients)."""

    def __init__(self, config: dict, websocket: WebSocket) -> None:  # noqa: D107 - replaces the library's
        RemoteProtocolBase.__init__(self, websocket)
        event = self.recv(REQUEST_TIMEOUT_S)
        if not isinstance(event, dict) or event.get("type") != "bus_request":
            raise RemoteServerError("the client did not send a bus request")
        self.config = dict(config)  # backend options a client asks for are ignored
        try:
            self.bus = can.interface.Bus(**self.config)
        except Exception as exc:  # reported to the client by the library, then the connection ends
            self.terminate(exc)
            raise
        self.send_bus_response(self.bus.channel_info)
        self.running = True
        self._send_tasks = {}
        self._send_thread = threading.Thread(target=self._send_to_client, daemon=True)

    def _send_to_client(self) -> None:
        """The bus's frames to the client; those already queued go together in one write (the library: one each).

        Nothing waits to fill a batch: the first frame goes as soon as it comes, with whatever came with it.
        """
        while self.running:
            try:
                batch, msg = [], self.bus.recv(0.5)
                while msg is not None:
                    batch.append(msg)
                    msg = self.bus.recv(0.0) if len(batch) < SEND_BATCH else None
            except Exception as err:  # as the library does: the client hears of it, the thread goes on
                log.exception(err)
                self.send_error(err)
                continue
            if not batch:
                continue
            if self._use_binary:
                self._ws.send_binary_many([binary_message(m) for m in batch])
            else:
                for m in batch:
                    self.send_msg(m)
        log.debug("bridge client's bus closed")
        self.bus.shutdown()

    def _receive_from_client(self) -> None:
        while self.running:
            try:
                event = self.recv()
            except (WebsocketClosed, OSError):  # the client went (a stop, a kill): not an error of ours
                break
            if isinstance(event, can.Message):
                self.bus.send(event)
            elif event is not None:
                self.send_error(RemoteServerError(f"{event.get('type')!r} is not served: send every frame yourself"))


class _Handler(ClientRequestHandler):
    """A WebSocket upgrade with no Origin (or an allowed one) and the token, else 403; never a file (404)."""

    def setup(self) -> None:
        super().setup()
        self.request.settimeout(HEADER_TIMEOUT_S)  # a client that never finishes its request is dropped
        self._deadline = threading.Timer(REQUEST_DEADLINE_S, self._drop_slow_client)
        self._deadline.daemon = True
        self._deadline.start()

    def _drop_slow_client(self) -> None:
        """The request (headers and bus request) did not arrive within its deadline: close the socket."""
        log.info("bridge client dropped: no complete request within %.0f s", REQUEST_DEADLINE_S)
        try:
            self.request.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass

    def finish(self) -> None:
        self._deadline.cancel()
        super().finish()

    def do_GET(self) -> None:
        server: SecureRemoteServer = self.server  # type: ignore[assignment]
        if self.headers.get("Upgrade", "").lower() != "websocket":
            server.refuse("a plain HTTP request", self.path)
            self.send_error(404)
            return
        reason = server.check(self.headers)
        if not reason and not self.headers.get("Sec-WebSocket-Key"):
            reason = "a WebSocket request without a key"
        if reason:
            server.refuse(reason, self.path)
            self.send_error(403)
            return
        if not server.slots.acquire(blocking=False):
            server.refuse("too many clients", self.path)
            self.send_error(503)
            return
        try:
            self.request.settimeout(None)
            self._serve_websocket()
        finally:
            server.slots.release()

    def _serve_websocket(self) -> None:
        self.send_response(101)
        self.send_header("Upgrade", "websocket")
        self.send_header("Connection", "Upgrade")
        self.send_header("Sec-WebSocket-Accept", get_accept_key(self.headers["Sec-WebSocket-Key"]))
        asked = [p.strip() for p in self.headers.get("Sec-WebSocket-Protocol", "can.json.v1").split(",")]
        protocol = "can.binary+json.v1" if "can.binary+json.v1" in asked else "can.json.v1"
        self.send_header("Sec-WebSocket-Protocol", protocol)
        self.end_headers()
        try:
            session = _Protocol(self.server.config, FastWebSocket(None, protocol, sock=self.request))
        except (RemoteServerError, WebsocketClosed, OSError, ValueError, can.CanError) as err:
            log.info("bridge client dropped before its bus request: %s", err)
            return
        self._deadline.cancel()  # a whole request in time: the connection may now live as long as it likes
        session.run()
        self.close_connection = True

    def send_error(self, code: int, message: str | None = None, explain: str | None = None) -> None:
        """A bare status line: no page that names the server's files or version."""
        self.close_connection = True
        self.send_response_only(code)
        self.send_header("Content-Length", "0")
        self.send_header("Connection", "close")
        self.end_headers()

    def version_string(self) -> str:
        return "hubot-canbus"


class SecureRemoteServer(RemoteServer):
    """python-can-remote's server on loopback, with Origin and token checks and no file serving."""

    def __init__(self, host: str, port: int, token: str, origins: list[str], **bus_config) -> None:
        check_loopback(host)
        self.token = token.encode("ascii")
        self.origins = set(origins)
        self.slots = threading.BoundedSemaphore(MAX_CLIENTS)
        self.refused = 0
        self._rlog = RateLimitedLog(log, period_s=5.0)
        RemoteServer.__init__(self, host=host, port=port, **bus_config)
        self.RequestHandlerClass = _Handler

    def check(self, headers) -> str:
        """Why a WebSocket request is refused ('' when it is accepted)."""
        origin = headers.get("Origin")
        if origin is not None and origin not in self.origins:
            return f"a foreign Origin {origin[:80]!r}"
        scheme, _, given = (headers.get(AUTH_HEADER) or "").partition(" ")
        if scheme.lower() != "bearer" or not hmac.compare_digest(given.strip().encode("ascii", "replace"), self.token):
            return "no or a wrong token"
        return ""

    def refuse(self, reason: str, path: str) -> None:
        self.refused += 1
        self._rlog.warning("refused", "refused %s for %r (%d refused so far)", reason, path[:80], self.refused)


class Bridge:
    """The secured python-can-remote server on a thread; ``close()`` stops it."""

    def __init__(self, cfg: CanConfig) -> None:
        check_loopback(cfg.bridge_host)
        check_port_free(cfg.bridge_host, cfg.bridge_port)
        logging.getLogger("can_remote").setLevel(logging.WARNING)
        token = ensure_token(cfg.bridge_token_file)
        self.server = SecureRemoteServer(cfg.bridge_host, cfg.bridge_port, token, cfg.bridge_allowed_origins,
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
        while not self.stop.wait(0.25):
            beat(healthy=self.bridge._thread.is_alive())  # the watchdog is fed while the server thread serves


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hubot-canbus", description=__doc__.splitlines()[0])
    add_common_flags(parser)
    cfg = load_or_die(parser.parse_args(argv))
    return run_process("canbus", cfg, BridgeApp)


if __name__ == "__main__":
    sys.exit(main())
