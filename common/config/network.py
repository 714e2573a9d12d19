"""Config sections for the two buses: Zenoh and CAN."""
from __future__ import annotations

import ipaddress
import re
import socket
from dataclasses import dataclass, field

from common.config import _fields as f

CAN_INTERFACES = ("socketcan", "remote", "virtual")
#: ``can.protocol``: hubot (common/can/hubot.dbc on every node) or cia402 (the joints as CiA 402 drives).
CAN_PROTOCOLS = ("hubot", "cia402")
ENDPOINT_PROTOCOLS = ("tcp", "udp", "tls", "quic", "unixsock-stream")
WILDCARD_HELP = "a wildcard address (all interfaces) is not allowed; name the interface's address (e.g. 127.0.0.1)"


def is_wildcard_host(host: str) -> bool:
    """True for every spelling of "all interfaces": '', 0, 0.0.0.0, ::, [::], ::ffff:0.0.0.0, 0x0, ..."""
    h = host.strip().strip("[]").split("%", 1)[0].strip()  # brackets and an IPv6 zone (fe80::1%eth0)
    if not h:
        return True
    try:
        addr = ipaddress.ip_address(h)
    except ValueError:
        pass
    else:
        mapped = getattr(addr, "ipv4_mapped", None)
        return addr.is_unspecified or (mapped is not None and mapped.is_unspecified)
    try:  # the legacy forms the C resolver still binds: "0", "0.0", "0x0", "00"
        return socket.inet_aton(h) == b"\0\0\0\0"
    except OSError:
        return False  # a host name: resolved at connect time, never a wildcard spelling


def check_endpoint(section: str, key: str, value: object) -> None:
    """A Zenoh endpoint ``PROTO/HOST:PORT`` (metadata after '?' or '#' allowed) with a concrete host."""
    f.text(section, key, value)
    assert isinstance(value, str)
    proto, _, rest = value.partition("/")
    address = rest.split("#", 1)[0].split("?", 1)[0]
    if proto not in ENDPOINT_PROTOCOLS:
        f.fail(section, key, value, "must look like 'tcp/127.0.0.1:7447'")
    if proto == "unixsock-stream":
        if not address:
            f.fail(section, key, value, "must name a socket path, e.g. 'unixsock-stream//run/hubot.sock'")
        return
    if address.startswith("["):  # [v6]:port
        host, close, tail = address[1:].partition("]")
        port = tail[1:] if tail.startswith(":") else ""
        if not close:
            f.fail(section, key, value, "must look like 'tcp/[::1]:7447'")
    elif ":" in address:
        host, _, port = address.rpartition(":")
    else:
        host, port = address, ""
    if is_wildcard_host(host) or (not address.startswith("[") and is_wildcard_host(address)):
        f.fail(section, key, value, WILDCARD_HELP)
    if not port.isdigit() or int(port) > 65535:
        f.fail(section, key, value, "must look like 'tcp/127.0.0.1:7447' (a port 0-65535)")


@dataclass
class ZenohConfig:
    """How every process joins the Zenoh network (peer mode, no multicast scouting)."""

    prefix: str = "hubot"
    #: The entry endpoint: the motion process listens here, everything else connects.
    entry: str = "tcp/127.0.0.1:7447"
    #: Extra endpoints a process listens on (empty: an ephemeral loopback port).
    listen: list[str] = field(default_factory=list)
    #: Lease after which a silent peer is declared gone (ms): ~1 s detection.
    lease_ms: int = 1000
    #: Connect retry period (ms): a returning peer reconnects in well under 1 s.
    retry_period_ms: int = 100
    retry_period_max_ms: int = 200
    #: Name this process authenticates as (Zenoh user/password); used only with password_file (docs/security.md).
    user: str = ""
    #: File whose first line is this user's password, readable by its owner only ({user} = zenoh.user); empty: no auth.
    password_file: str = ""
    #: Listening process: the user:password dictionary it checks every connecting process against.
    users_file: str = ""
    #: Listening process: Zenoh JSON5 file with the access_control policy it enforces (deploy/zenoh/acl.json5).
    acl_file: str = ""
    #: tls/ endpoints: CA certificate the connecting processes verify the entry's certificate against.
    tls_ca_file: str = ""
    #: tls/ endpoints: the listening process's certificate and private key (deploy/make-certs.sh makes them).
    tls_cert_file: str = ""
    tls_key_file: str = ""
    #: The motion process takes at most this many samples per second from each connection on each sensing
    #: stream key (hubot/sensing/hand, hubot/sensing/human; the camera's rate is 30); Zenoh drops the rest
    #: before they reach Python, so a flood there cannot delay the e-stop. 0: no limit. The operator keys
    #: (e-stop, mode) are never limited.
    sensing_ingress_max_hz: float = 240.0

    def __post_init__(self) -> None:
        s = "zenoh"
        f.number(s, "sensing_ingress_max_hz", self.sensing_ingress_max_hz, lo=0.0, hi=100000.0)
        self._check_auth(s)
        f.text(s, "prefix", self.prefix)
        if self.prefix.startswith("/") or self.prefix.endswith("/") or any(c in self.prefix for c in "*$?#"):
            f.fail(s, "prefix", self.prefix, "must be a plain key like 'hubot' or 'lab/hubot2'")
        check_endpoint(s, "entry", self.entry)
        if not isinstance(self.listen, list):
            f.fail(s, "listen", self.listen, "must be a list of endpoints")
        for i, ep in enumerate(self.listen):
            check_endpoint(s, f"listen[{i}]", ep)
        f.number(s, "lease_ms", self.lease_ms, lo=100, hi=60000, integer=True)
        f.number(s, "retry_period_ms", self.retry_period_ms, lo=10, hi=10000, integer=True)
        f.number(s, "retry_period_max_ms", self.retry_period_max_ms, lo=self.retry_period_ms, hi=60000, integer=True)

    @property
    def authenticated(self) -> bool:
        """True when this process presents credentials (and connects as a Zenoh client of the entry)."""
        return bool(self.password_file)

    def _check_auth(self, s: str) -> None:
        """Shapes only; the files themselves are checked when a session opens (common/zenoh_session.py)."""
        for key in ("user", "password_file", "users_file", "acl_file", "tls_ca_file", "tls_cert_file", "tls_key_file"):
            f.text(s, key, getattr(self, key), empty_ok=True)
        if self.user and not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", self.user):
            f.fail(s, "user", self.user, "must be a plain name: letters, digits, '_' or '-'")
        if self.password_file and not self.user:
            f.fail(s, "user", self.user, "must name this process's user when zenoh.password_file is set")
        if bool(self.tls_cert_file) != bool(self.tls_key_file):
            f.fail(s, "tls_key_file" if self.tls_cert_file else "tls_cert_file", "",
                   "tls_cert_file and tls_key_file go together")


@dataclass
class CanConfig:
    """The servo bus: python-can backend, rates and the servo watchdog."""

    #: python-can backend: socketcan (can0/vcan0), remote (python-can-remote bridge), virtual (one process).
    interface: str = "remote"
    #: socketcan: the interface name; remote: ws://HOST:PORT/; virtual: a channel name.
    channel: str = "ws://127.0.0.1:54701/"
    #: hubot-canbus: address and port of the python-can-remote server (loopback by default).
    bridge_host: str = "127.0.0.1"
    bridge_port: int = 54701
    #: The bus the bridge serves: a virtual channel on machines without SocketCAN.
    bridge_interface: str = "virtual"
    bridge_channel: str = "hubot"
    #: The bridge's client token: made (mode 0600) by hubot-canbus at first start, read by every bus client.
    bridge_token_file: str = "~/.local/state/hubot/canbus.token"
    #: WebSocket Origins the bridge accepts besides none (a browser page must be listed here to connect).
    bridge_allowed_origins: list[str] = field(default_factory=list)
    #: The joints' servo protocol: hubot (common/can/hubot.dbc) or cia402 (CiA 402 drives over CANopen;
    #: the wheels stay on the Hubot protocol). The sim and the motion process must agree.
    protocol: str = "hubot"
    command_rate_hz: float = 100.0
    state_rate_hz: float = 50.0
    heartbeat_rate_hz: float = 10.0
    #: A servo that hears no JointCommand for this long holds position and sets its flag.
    watchdog_timeout_ms: float = 60.0
    #: The controller declares a servo lost when its heartbeat is silent this long.
    heartbeat_timeout_ms: float = 350.0

    def __post_init__(self) -> None:
        s = "can"
        f.choice(s, "interface", self.interface, CAN_INTERFACES)
        f.choice(s, "protocol", self.protocol, CAN_PROTOCOLS)
        f.text(s, "channel", self.channel)
        if not isinstance(self.bridge_host, str) or is_wildcard_host(self.bridge_host):
            f.fail(s, "bridge_host", self.bridge_host, "a wildcard or empty address is not allowed: the bridge carries "
                   "the servo bus, bind a concrete address such as 127.0.0.1")
        f.number(s, "bridge_port", self.bridge_port, lo=1, hi=65535, integer=True)
        f.choice(s, "bridge_interface", self.bridge_interface, ("virtual", "socketcan"))
        f.text(s, "bridge_channel", self.bridge_channel)
        f.text(s, "bridge_token_file", self.bridge_token_file)
        if not isinstance(self.bridge_allowed_origins, list) or not all(
                isinstance(o, str) and o.startswith(("http://", "https://")) for o in self.bridge_allowed_origins):
            f.fail(s, "bridge_allowed_origins", self.bridge_allowed_origins, "must be a list of origins like 'http://127.0.0.1:8080'")
        f.number(s, "command_rate_hz", self.command_rate_hz, lo=1.0, hi=1000.0)
        f.number(s, "state_rate_hz", self.state_rate_hz, lo=1.0, hi=1000.0)
        f.number(s, "heartbeat_rate_hz", self.heartbeat_rate_hz, lo=0.5, hi=100.0)
        f.number(s, "watchdog_timeout_ms", self.watchdog_timeout_ms, lo=1000.0 / self.command_rate_hz * 2, hi=5000.0)
        f.number(s, "heartbeat_timeout_ms", self.heartbeat_timeout_ms, lo=1000.0 / self.heartbeat_rate_hz * 2, hi=10000.0)
