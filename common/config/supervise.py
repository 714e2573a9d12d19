"""Config section for ``hubot up``'s supervision of its children (restart, backoff, start limit, hang)."""
from __future__ import annotations

from dataclasses import dataclass

from common.config import _fields as f


@dataclass
class SuperviseConfig:
    """How ``hubot up`` restarts a crashed or hung child, like systemd's Restart=on-failure."""

    #: Delay before the first restart of a failed child (s); it doubles per restart in the window.
    restart_delay_s: float = 0.5
    #: Longest delay between restarts (s).
    restart_delay_max_s: float = 8.0
    #: At most this many restarts of one child within start_limit_interval_s; one more stops the stack.
    start_limit_burst: int = 5
    start_limit_interval_s: float = 60.0
    #: A child whose main loop sends no heartbeat (WATCHDOG=1) for this long is hung: killed and restarted (s).
    #: As the units' WatchdogSec=5: a 3 s stall (beats come every quarter of it) is a pause, not a hang.
    watchdog_s: float = 5.0
    #: A child that sends no heartbeat and whose liveliness token is gone this long is hung (s).
    liveliness_timeout_s: float = 5.0
    #: A (re)started child must say READY=1 within this time (s).
    ready_timeout_s: float = 60.0

    def __post_init__(self) -> None:
        s = "supervise"
        f.number(s, "restart_delay_s", self.restart_delay_s, lo=0.0, hi=60.0)
        f.number(s, "restart_delay_max_s", self.restart_delay_max_s, lo=self.restart_delay_s, hi=600.0)
        f.number(s, "start_limit_burst", self.start_limit_burst, lo=0, hi=1000, integer=True)
        f.number(s, "start_limit_interval_s", self.start_limit_interval_s, lo=1.0, hi=3600.0)
        f.number(s, "watchdog_s", self.watchdog_s, lo=0.5, hi=600.0)
        f.number(s, "liveliness_timeout_s", self.liveliness_timeout_s, lo=0.5, hi=600.0)
        f.number(s, "ready_timeout_s", self.ready_timeout_s, lo=1.0, hi=600.0)
