"""Checks used by the config dataclasses' ``__post_init__``: one clear line per bad value."""
from __future__ import annotations

import ipaddress
import math
from typing import Any, Iterable

from common.errors import ConfigError


def fail(section: str, key: str, value: Any, allowed: str) -> None:
    """Raise the one-line error every bad config value gets."""
    raise ConfigError(f"config [{section}] {key} = {value!r}: {allowed}")


def number(section: str, key: str, value: Any, *, lo: float | None = None, hi: float | None = None,
           lo_open: bool = False, integer: bool = False) -> None:
    """Check that ``value`` is a finite number within [lo, hi] (or (lo, hi] if ``lo_open``)."""
    kind = "an integer" if integer else "a number"
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type or (not integer and not math.isfinite(value)):
        fail(section, key, value, f"must be {kind}")
    if lo is not None and (value <= lo if lo_open else value < lo):
        fail(section, key, value, f"must be {'>' if lo_open else '>='} {lo}" + (f" and <= {hi}" if hi is not None else ""))
    if hi is not None and value > hi:
        fail(section, key, value, f"must be <= {hi}" + (f" and {'>' if lo_open else '>='} {lo}" if lo is not None else ""))


def choice(section: str, key: str, value: Any, allowed: Iterable[str]) -> None:
    """Check that ``value`` is one of ``allowed``."""
    allowed = list(allowed)
    if value not in allowed:
        fail(section, key, value, "must be one of " + ", ".join(repr(a) for a in allowed))


def text(section: str, key: str, value: Any, *, empty_ok: bool = False) -> None:
    """Check that ``value`` is a string (non-empty unless ``empty_ok``)."""
    if not isinstance(value, str) or (not empty_ok and not value):
        fail(section, key, value, "must be a non-empty string" if not empty_ok else "must be a string")


def endpoint(section: str, key: str, value: Any) -> None:
    """Check a Zenoh endpoint: ``tcp/HOST:PORT`` with a concrete host (no wildcard binds)."""
    text(section, key, value)
    proto, _, rest = value.partition("/")
    host, _, port = rest.rpartition(":")
    if proto not in ("tcp", "udp", "unixsock-stream") or (proto != "unixsock-stream" and (not host or not port.isdigit())):
        fail(section, key, value, "must look like 'tcp/127.0.0.1:7447'")
    if is_wildcard(host):
        fail(section, key, value, "a wildcard address is not allowed; name the interface's address (e.g. 127.0.0.1)")


def is_wildcard(host: str) -> bool:
    """True for an unspecified address (all interfaces), which this project never binds."""
    try:
        return ipaddress.ip_address(host.strip("[]")).is_unspecified
    except ValueError:
        return False


def bool_(section: str, key: str, value: Any) -> None:
    """Check that ``value`` is a boolean."""
    if not isinstance(value, bool):
        fail(section, key, value, "must be true or false")
