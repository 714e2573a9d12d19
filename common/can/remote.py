"""The CAN bridge's client token, and a python-can-remote client that presents it (docs/security.md).

hubot-canbus creates the token file (mode 0600) at its first start; every bus client reads it
and sends it in the WebSocket handshake as ``Authorization: Bearer <token>``.
"""
from __future__ import annotations

import base64
import logging
import os
import secrets
import stat
from http.client import HTTPConnection, HTTPSConnection
from pathlib import Path
from urllib.parse import urlparse

import can
from can_remote.client import RemoteBus, RemoteClientProtocol
from can_remote.websocket import get_accept_key

from common.can.fast_websocket import FastWebSocket, binary_message
from common.errors import BusError

#: The handshake header that carries the token.
AUTH_HEADER = "Authorization"
TOKEN_BYTES = 32
PROTOCOLS = ["can.binary+json.v1", "can.json.v1"]


class TokenMissing(BusError):
    """No token file: the bridge has never started as this user (or another can.bridge_token_file is set)."""


def _check_private(p: Path, st: os.stat_result, *, owner: bool) -> None:
    if st.st_mode & 0o077:
        raise BusError(f"the CAN bridge token {p} is readable by others (mode {stat.S_IMODE(st.st_mode):o}): "
                       f"delete it and restart hubot-canbus, which makes a new one with mode 600")
    if owner and st.st_uid != os.geteuid():
        raise BusError(f"the CAN bridge token {p} belongs to uid {st.st_uid}, not to this user: delete it and restart "
                       f"hubot-canbus (can.bridge_token_file)")


def read_token(path: str, *, owner: bool = False) -> str:
    """The token in ``path``; BusError saying what to do when it is missing, unreadable, public or short."""
    p = Path(path).expanduser()
    try:
        st = p.stat()
        text = p.read_text(encoding="ascii", errors="replace").strip()
    except FileNotFoundError:
        raise TokenMissing(f"no CAN bridge token at {p} (can.bridge_token_file): hubot-canbus makes it when it "
                           f"starts - is it running, as this user?") from None
    except OSError as err:
        raise BusError(f"the CAN bridge token {p} cannot be read ({err.strerror}): run as the bridge's user") from None
    _check_private(p, st, owner=owner)
    if len(text) < TOKEN_BYTES:
        raise BusError(f"the CAN bridge token {p} is empty or too short: delete it and restart hubot-canbus")
    return text


def ensure_token(path: str) -> str:
    """The bridge's token: read it, or make it at first start (0600 in a 0700 directory, created atomically)."""
    p = Path(path).expanduser()
    try:
        p.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        if not p.exists():
            tmp = p.with_name(f".{p.name}.{os.getpid()}.tmp")
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            try:
                os.write(fd, (secrets.token_hex(TOKEN_BYTES) + "\n").encode("ascii"))
                os.fsync(fd)
            finally:
                os.close(fd)
            try:
                os.link(tmp, p)  # atomic: a bridge starting at the same moment keeps the first token
            except FileExistsError:
                pass
            finally:
                tmp.unlink()
    except OSError as err:
        raise BusError(f"cannot create the CAN bridge token {p} ({err.strerror}): set can.bridge_token_file to a "
                       f"file this user may write") from None
    return read_token(path, owner=True)


class BridgeRefused(can.CanError):
    """The bridge answered but refused this client (wrong token or Origin, or too many clients)."""


class _TokenWebSocket(FastWebSocket):
    """python-can-remote's client WebSocket with its handshake checked explicitly (it only asserts)."""

    def connect(self, protocols, headers=None, ssl_context=None):
        o = urlparse(self.url, scheme="ws")
        conn = HTTPSConnection(o.netloc, context=ssl_context, timeout=5.0) if o.scheme == "wss" else \
            HTTPConnection(o.netloc, timeout=5.0)
        self._ssl = o.scheme == "wss"
        key = base64.b64encode(secrets.token_bytes(16)).decode()
        headers = dict(headers or {}, **{"User-Agent": f"hubot python-can/{can.__version__}", "Upgrade": "websocket",
                                         "Connection": "Upgrade", "Sec-WebSocket-Key": key,
                                         "Sec-WebSocket-Version": "13", "Sec-WebSocket-Protocol": ",".join(protocols)})
        conn.request("GET", o.path or "/", headers=headers)
        res = conn.getresponse()
        if res.status != 101:
            raise BridgeRefused(f"HTTP {res.status} {res.reason}")
        if (res.getheader("Upgrade") or "").lower() != "websocket" or res.getheader("Sec-WebSocket-Accept") != get_accept_key(key):
            raise can.CanError("the bridge's WebSocket handshake is malformed")
        self.protocol = res.getheader("Sec-WebSocket-Protocol")
        if self.protocol not in protocols:
            raise can.CanError(f"the bridge chose an unsupported protocol {self.protocol!r}")
        self.socket = conn.sock
        self.socket.settimeout(None)


class TokenRemoteBus(RemoteBus):
    """A python-can-remote bus that presents the bridge token in its handshake."""

    def __init__(self, channel: str, token: str, **config) -> None:  # noqa: D107 - mirrors RemoteBus
        url = channel if "://" in channel else "ws://" + channel
        websocket = _TokenWebSocket(url, PROTOCOLS, headers={AUTH_HEADER: f"Bearer {token}"})
        self.remote_protocol = RemoteClientProtocol(config, websocket)
        self.socket = websocket.socket
        self.channel_info = self.remote_protocol.channel_info
        self.channel = channel
        can.BusABC.__init__(self, channel)

    def send_many(self, msgs: list[can.Message]) -> None:
        """Several frames in one write to the bridge (a command cycle); the bridge puts them on the bus in order."""
        if not self.remote_protocol._use_binary:
            for m in msgs:
                self.send(m)
            return
        payloads = []
        for m in msgs:
            if m.is_fd or m.is_error_frame:
                raise ValueError("send_many carries classic data and remote frames only")
            payloads.append(binary_message(m))
        self.remote_protocol._ws.send_binary_many(payloads)

    def shutdown(self) -> None:
        """Close the connection; a bridge that is already gone is not an error (it went first)."""
        try:
            super().shutdown()
        except OSError as err:
            logging.getLogger(__name__).debug("bridge gone before the client closed: %s", err)
            can.BusABC.shutdown(self)
