"""Config section for ``hubot view``: where the live Foxglove server listens and what it keeps."""
from __future__ import annotations

from dataclasses import dataclass

from common.config import _fields as f
from common.config.network import is_wildcard_host


@dataclass
class ViewConfig:
    """The live viewer (``hubot view``, ``hubot demo --view``): a Foxglove WebSocket server."""

    #: Address the WebSocket server binds (loopback by default; a wildcard is refused: the server has no login).
    host: str = "127.0.0.1"
    #: Its port (8765 is Foxglove's usual one); 0 picks a free port and prints it.
    port: int = 8765
    #: Messages buffered per connected viewer; when a viewer reads slower, its oldest data is dropped.
    backlog: int = 64
    #: Length of the glove's and the robot hand's paths drawn in the image and the 3D scene (s).
    path_s: float = 6.0
    #: Longest the server may fall behind the stack; older samples waiting for it are dropped (s).
    max_lag_s: float = 0.5
    #: ``hubot view`` lowers its own CPU priority by this much (Unix nice, 0-19): on a robot's CPU the
    #: stack's processes win every contention with the viewer.
    nice: int = 10

    def __post_init__(self) -> None:
        s = "view"
        if not isinstance(self.host, str) or is_wildcard_host(self.host):
            f.fail(s, "host", self.host, "a wildcard or empty address is not allowed: the viewer has no login, "
                   "bind a concrete address such as 127.0.0.1")
        f.number(s, "port", self.port, lo=0, hi=65535, integer=True)
        f.number(s, "backlog", self.backlog, lo=1, hi=100000, integer=True)
        f.number(s, "path_s", self.path_s, lo=0.0, hi=600.0)
        f.number(s, "max_lag_s", self.max_lag_s, lo=0.01, hi=60.0)
        f.number(s, "nice", self.nice, lo=0, hi=19, integer=True)
