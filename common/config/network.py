"""Config sections for the two buses: Zenoh and CAN."""
from __future__ import annotations

from dataclasses import dataclass, field

from common.config import _fields as f

CAN_INTERFACES = ("socketcan", "remote", "virtual")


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

    def __post_init__(self) -> None:
        s = "zenoh"
        f.text(s, "prefix", self.prefix)
        if self.prefix.startswith("/") or self.prefix.endswith("/") or any(c in self.prefix for c in "*$?#"):
            f.fail(s, "prefix", self.prefix, "must be a plain key like 'hubot' or 'lab/hubot2'")
        f.endpoint(s, "entry", self.entry)
        if not isinstance(self.listen, list):
            f.fail(s, "listen", self.listen, "must be a list of endpoints")
        for i, ep in enumerate(self.listen):
            f.endpoint(s, f"listen[{i}]", ep)
        f.number(s, "lease_ms", self.lease_ms, lo=100, hi=60000, integer=True)
        f.number(s, "retry_period_ms", self.retry_period_ms, lo=10, hi=10000, integer=True)
        f.number(s, "retry_period_max_ms", self.retry_period_max_ms, lo=self.retry_period_ms, hi=60000, integer=True)


@dataclass
class CanConfig:
    """The servo bus: python-can backend, rates and the servo watchdog."""

    #: python-can backend: socketcan (can0/vcan0), remote (python-can-remote bridge), virtual (one process).
    interface: str = "remote"
    #: socketcan: the interface name; remote: ws://HOST:PORT/; virtual: a channel name.
    channel: str = "ws://127.0.0.1:54701/"
    bitrate: int = 1_000_000
    #: hubot-canbus: address and port of the python-can-remote server (loopback by default).
    bridge_host: str = "127.0.0.1"
    bridge_port: int = 54701
    #: The bus the bridge serves: a virtual channel on machines without SocketCAN.
    bridge_interface: str = "virtual"
    bridge_channel: str = "hubot"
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
        f.text(s, "channel", self.channel)
        f.number(s, "bitrate", self.bitrate, lo=10_000, hi=1_000_000, integer=True)
        f.text(s, "bridge_host", self.bridge_host)
        if not self.bridge_host or f.is_wildcard(self.bridge_host):
            f.fail(s, "bridge_host", self.bridge_host, "the bridge has no authentication: bind a concrete address such as 127.0.0.1")
        f.number(s, "bridge_port", self.bridge_port, lo=1, hi=65535, integer=True)
        f.choice(s, "bridge_interface", self.bridge_interface, ("virtual", "socketcan"))
        f.text(s, "bridge_channel", self.bridge_channel)
        f.number(s, "command_rate_hz", self.command_rate_hz, lo=1.0, hi=1000.0)
        f.number(s, "state_rate_hz", self.state_rate_hz, lo=1.0, hi=1000.0)
        f.number(s, "heartbeat_rate_hz", self.heartbeat_rate_hz, lo=0.5, hi=100.0)
        f.number(s, "watchdog_timeout_ms", self.watchdog_timeout_ms, lo=1000.0 / self.command_rate_hz * 2, hi=5000.0)
        f.number(s, "heartbeat_timeout_ms", self.heartbeat_timeout_ms, lo=1000.0 / self.heartbeat_rate_hz * 2, hi=10000.0)
