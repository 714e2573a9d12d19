"""The one way every process and tool opens Zenoh: no multicast scouting, explicit endpoints, auth when configured.

Lease and connect-retry are tuned so a lost peer is noticed in about 1 s and a returning
one reconnects in ~100-200 ms (docs/architecture.md, "Zenoh").
"""
from __future__ import annotations

import json
import logging
import threading
from pathlib import Path
from typing import Callable, Mapping, TypeVar

import zenoh

from common.config.network import ZenohConfig
from common.errors import BusError, ConfigError, MessageError
from common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)
M = TypeVar("M")


def _path(key: str, value: str, *, private: bool = False, user: str = "") -> str:
    """A configured file, expanded and checked readable (and, for a secret, by its owner only): one clear line if not."""
    p = Path(value.replace("{user}", user)).expanduser()
    try:
        mode = p.stat().st_mode
        with p.open("rb"):
            pass
    except FileNotFoundError:
        raise ConfigError(f"config [zenoh] {key} = {value!r}: {p} does not exist") from None
    except OSError as err:
        raise ConfigError(f"config [zenoh] {key} = {value!r}: {p} cannot be read ({err.strerror})") from None
    if private and mode & 0o077:
        raise ConfigError(f"config [zenoh] {key} = {value!r}: {p} is readable by others (mode {mode & 0o777:o}); "
                          f"chmod 600 it")
    return str(p)


def _password(cfg: ZenohConfig) -> str:
    path = _path("password_file", cfg.password_file, private=True, user=cfg.user)
    lines = Path(path).read_text(encoding="utf-8", errors="replace").splitlines()
    if not lines or not lines[0].strip():
        raise ConfigError(f"config [zenoh] password_file = {cfg.password_file!r}: {path} is empty")
    return lines[0].strip()


def _base(cfg: ZenohConfig, client: bool) -> zenoh.Config:
    """The listening process starts from the access-control file when one is configured; the rest from defaults."""
    if client or not cfg.acl_file:
        return zenoh.Config()
    path = _path("acl_file", cfg.acl_file)
    try:
        conf = zenoh.Config.from_file(path)
        acl = json.loads(conf.get_json("access_control"))
    except (zenoh.ZError, ValueError) as err:
        raise ConfigError(f"config [zenoh] acl_file = {cfg.acl_file!r}: not a valid Zenoh JSON5 config ({err})") from None
    if not isinstance(acl, dict) or acl.get("enabled") is not True:
        raise ConfigError(f"config [zenoh] acl_file = {cfg.acl_file!r}: has no access_control with enabled: true")
    return conf


def _security(conf: zenoh.Config, cfg: ZenohConfig, client: bool, listen: list[str], connect: list[str]) -> None:
    """User/password and TLS settings (docs/security.md); nothing is set when none is configured."""
    if cfg.authenticated:
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(cfg.user))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(_password(cfg)))
    if cfg.users_file and not client:
        conf.insert_json5("transport/auth/usrpwd/dictionary_file",
                          json.dumps(_path("users_file", cfg.users_file, private=True)))
    elif cfg.authenticated and not client:
        raise ConfigError("config [zenoh] users_file = '': a listening process with credentials refuses every "
                          "connecting process without a user:password dictionary")
    tls_out = [ep for ep in connect if ep.startswith("tls/")]
    tls_in = [ep for ep in listen if ep.startswith("tls/")]
    if cfg.tls_ca_file:
        conf.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(_path("tls_ca_file", cfg.tls_ca_file)))
    elif tls_out:
        raise ConfigError(f"config [zenoh] tls_ca_file = '': needed to verify {tls_out[0]}")
    if tls_in:
        if not cfg.tls_cert_file:
            raise ConfigError(f"config [zenoh] tls_cert_file = '': listening on {tls_in[0]} needs a certificate and key")
        conf.insert_json5("transport/link/tls/listen_certificate", json.dumps(_path("tls_cert_file", cfg.tls_cert_file)))
        conf.insert_json5("transport/link/tls/listen_private_key",
                          json.dumps(_path("tls_key_file", cfg.tls_key_file, private=True)))


def zenoh_config(cfg: ZenohConfig, *, listen: list[str] | None = None, connect: list[str] | None = None,
                 client: bool = False, connect_timeout_ms: int = -1) -> zenoh.Config:
    """A zenoh.Config for this project: multicast scouting off, the given endpoints only, auth/TLS/ACL when configured.

    ``client``: a Zenoh client of the entry (which routes for it and enforces the ACL); else a peer.
    """
    conf = _base(cfg, client)
    conf.insert_json5("mode", '"client"' if client else '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "true")
    # Listen only where asked: a default zenoh peer would listen on every interface. A client listens nowhere.
    listen = [] if client else (list(listen) if listen else ["tcp/127.0.0.1:0"])
    conf.insert_json5("listen/endpoints", json.dumps(listen))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect or [])))
    conf.insert_json5("transport/link/tx/lease", str(cfg.lease_ms))
    conf.insert_json5("transport/link/tx/keep_alive", "4")
    # `connect/retry` is null by default: the whole object must be inserted at once.
    conf.insert_json5("connect/retry", json.dumps({
        "period_init_ms": cfg.retry_period_ms,
        "period_max_ms": cfg.retry_period_max_ms,
        "period_increase_factor": 1.5,
    }))
    conf.insert_json5("connect/timeout_ms", str(int(connect_timeout_ms)))
    conf.insert_json5("connect/exit_on_failure", "false")
    _security(conf, cfg, client, listen, list(connect or []))
    return conf


def open_session(cfg: ZenohConfig, *, role: str = "connect", extra_listen: list[str] | None = None,
                 connect_timeout_s: float | None = None,
                 ingress_max_hz: Mapping[str, float] | None = None) -> zenoh.Session:
    """Open a session: ``role="listen"`` listens on the entry endpoint, ``"connect"`` connects to it.

    With credentials (``zenoh.password_file``) a connecting process is a Zenoh client of the entry; it then
    blocks until the entry accepts it, or ``connect_timeout_s`` passes (BusError). ``ingress_max_hz``: the
    most puts per second the session takes from each connection on each of these keys (Zenoh's ingress
    downsampling drops the rest before any callback runs).
    """
    listen = list(cfg.listen) + list(extra_listen or [])
    connect: list[str] = []
    if role == "listen":
        listen = [cfg.entry] + listen
    elif role == "connect":
        connect = [cfg.entry]
    else:
        raise ValueError(f"role must be 'listen' or 'connect', not {role!r}")
    client = role == "connect" and cfg.authenticated
    timeout_ms = -1 if connect_timeout_s is None else max(1, int(connect_timeout_s * 1000))
    conf = zenoh_config(cfg, listen=listen or None, connect=connect, client=client, connect_timeout_ms=timeout_ms)
    limits = {key: hz for key, hz in (ingress_max_hz or {}).items() if hz > 0}
    if limits:
        conf.insert_json5("downsampling", json.dumps([{
            "id": "ingress-limits", "flows": ["ingress"], "messages": ["put"],
            "rules": [{"key_expr": key, "freq": float(hz)} for key, hz in limits.items()]}]))
    try:
        return zenoh.open(conf)
    except zenoh.ZError as err:
        hint = ""
        if role == "listen":
            hint = (f" - is another hubot already listening on {cfg.entry}? Stop it, or choose another entry"
                    " endpoint with --connect / zenoh.entry")
        elif client:
            hint = (f" - is hubot-motion running there, and does it accept user {cfg.user!r} with the password in "
                    f"zenoh.password_file{' and the certificate in zenoh.tls_ca_file' if cfg.tls_ca_file else ''}? "
                    "(a refused login looks the same as no answer)")
        where = listen if role == "listen" else connect
        raise BusError(f"cannot open the Zenoh session ({role} {where}): {err}{hint}") from None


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
