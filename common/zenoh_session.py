"""The one way every process and tool opens Zenoh: peer mode, no multicast scouting, explicit endpoints.

Lease and connect-retry are tuned so a lost peer is noticed in about 1 s and a returning
one reconnects in ~100-200 ms (docs/architecture.md, "Zenoh").
"""
from __future__ import annotations

import json
import logging
import threading
from typing import Callable, TypeVar

import zenoh

from common.config.network import ZenohConfig
from common.errors import BusError, MessageError
from common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)
M = TypeVar("M")


def zenoh_config(cfg: ZenohConfig, *, listen: list[str] | None = None, connect: list[str] | None = None) -> zenoh.Config:
    """A zenoh.Config for this project: peer, multicast scouting off, the given endpoints only."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "true")
    # Listen only where asked: a default zenoh peer would listen on every interface.
    conf.insert_json5("listen/endpoints", json.dumps(list(listen) if listen else ["tcp/127.0.0.1:0"]))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect or [])))
    conf.insert_json5("transport/link/tx/lease", str(cfg.lease_ms))
    conf.insert_json5("transport/link/tx/keep_alive", "4")
    # `connect/retry` is null by default: the whole object must be inserted at once.
    conf.insert_json5("connect/retry", json.dumps({
        "period_init_ms": cfg.retry_period_ms,
        "period_max_ms": cfg.retry_period_max_ms,
        "period_increase_factor": 1.5,
    }))
    conf.insert_json5("connect/timeout_ms", "-1")
    conf.insert_json5("connect/exit_on_failure", "false")
    return conf


def open_session(cfg: ZenohConfig, *, role: str = "connect", extra_listen: list[str] | None = None) -> zenoh.Session:
    """Open a session: ``role="listen"`` listens on the entry endpoint, ``"connect"`` connects to it."""
    listen = list(cfg.listen) + list(extra_listen or [])
    connect: list[str] = []
    if role == "listen":
        listen = [cfg.entry] + listen
    elif role == "connect":
        connect = [cfg.entry]
    else:
        raise ValueError(f"role must be 'listen' or 'connect', not {role!r}")
    try:
        return zenoh.open(zenoh_config(cfg, listen=listen or None, connect=connect))
    except zenoh.ZError as err:
        hint = ""
        if role == "listen":
            hint = (f" - is another hubot already listening on {cfg.entry}? Stop it, or choose another entry"
                    " endpoint with --connect / zenoh.entry")
        raise BusError(f"cannot open the Zenoh session ({role} {listen or connect}): {err}{hint}") from None


class Inbox:
    """Counts and rate-limits the logging of malformed payloads, per key; shared by a process's subscribers."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.rejected: dict[str, int] = {}
        self._log = RateLimitedLog(log, period_s=5.0)

    @property
    def total_rejected(self) -> int:
        with self._lock:
            return sum(self.rejected.values())

    def reject(self, key: str, err: Exception) -> None:
        with self._lock:
            self.rejected[key] = self.rejected.get(key, 0) + 1
        self._log.warning(key, "rejected a payload on %s: %s", key, err)

    def subscribe(self, session: zenoh.Session, key: str, decode: Callable[[bytes], M],
                  handler: Callable[[M], None],
                  on_reject: Callable[[str, MessageError], None] | None = None) -> zenoh.Subscriber:
        """Subscribe with validation: ``decode`` raises MessageError on bad input; ``handler`` sees only good ones."""
        def callback(sample: zenoh.Sample) -> None:
            try:
                msg = decode(sample.payload.to_bytes())
            except MessageError as err:
                self.reject(str(sample.key_expr), err)
                if on_reject is not None:
                    on_reject(str(sample.key_expr), err)
                return
            try:
                handler(msg)
            except Exception:  # a handler bug must not kill the Zenoh callback thread silently
                log.exception("handler for %s failed", key)
        return session.declare_subscriber(key, callback)


def get_one(session: zenoh.Session, selector: str, timeout_s: float = 2.0) -> bytes | None:
    """The first OK reply to a query, or None if nothing answered within ``timeout_s``."""
    for reply in session.get(selector, timeout=timeout_s):
        if reply.ok is not None:
            return reply.ok.payload.to_bytes()
    return None


def alive_processes(session: zenoh.Session, pattern: str, timeout_s: float = 1.0) -> set[str]:
    """Names of the processes whose liveliness tokens match ``pattern`` right now."""
    out = set()
    for reply in session.liveliness().get(pattern, timeout=timeout_s):
        if reply.ok is not None:
            out.add(str(reply.ok.key_expr).rsplit("/", 1)[-1])
    return out
