"""``hubot replay FILE.mcap``: publish a recording back on Zenoh with its timing (``--rate`` scales it).

By default only what the sim published (``sim/**``: camera frames and truth) goes out, so
a live sensing and motion process run on the recorded world with no sim; ``--keys`` picks
other keys (relative to the prefix, Zenoh key expressions: ``sensing/hand``, ``**``).
"""
from __future__ import annotations

import threading
import time

import zenoh

from common.config import Config
from common.errors import HubotError
from common.zenoh_session import open_session
from hubot import mcap_io

DEFAULT_KEYS = ("sim/**",)


def _matchers(prefix: str, patterns: list[str] | tuple[str, ...]) -> list[zenoh.KeyExpr]:
    out = []
    for pat in patterns:
        try:
            out.append(zenoh.KeyExpr(f"{prefix}/{pat.strip('/')}"))
        except zenoh.ZError as err:
            raise HubotError(f"--keys {pat!r}: not a Zenoh key expression ({str(err).split(' at ')[0]})") from None
    return out


def replay(cfg: Config, path: str, *, rate: float = 1.0, keys: list[str] | tuple[str, ...] = DEFAULT_KEYS,
           stop: threading.Event | None = None, session: zenoh.Session | None = None,
           recorded_prefix: str | None = None) -> dict[str, int]:
    """Publish the matching messages of ``path`` at ``rate`` x their recorded pace; returns counts per key.

    Keys are moved from the recording's prefix (``recorded_prefix``, default the first key's
    first segment) to ``cfg.zenoh.prefix``. ``rate <= 0`` publishes as fast as possible. The whole
    file is read once first: a damaged chunk is refused with one line before anything is published.
    """
    mcap_io.verify(path)  # every chunk readable, before the first message goes out
    stop = stop or threading.Event()
    want = _matchers(cfg.zenoh.prefix, keys)
    own = session is None
    session = open_session(cfg.zenoh) if own else session
    pubs: dict[str, zenoh.Publisher] = {}
    counts: dict[str, int] = {}
    t0_ns = wall0 = None
    try:
        for msg in mcap_io.read(path):
            if stop.is_set():
                break
            old = recorded_prefix or msg.topic.split("/", 1)[0]
            key = cfg.zenoh.prefix + msg.topic[len(old):] if msg.topic.startswith(old) else msg.topic
            if not any(m.intersects(zenoh.KeyExpr(key)) for m in want):
                continue
            if t0_ns is None:
                t0_ns, wall0 = msg.log_time_ns, time.monotonic()
            if rate > 0:
                delay = wall0 + (msg.log_time_ns - t0_ns) / 1e9 / rate - time.monotonic()
                if delay > 0 and stop.wait(delay):
                    break
            pub = pubs.get(key)
            if pub is None:
                pub = pubs[key] = session.declare_publisher(key)
            pub.put(mcap_io.to_payload(msg.kind, msg.data))
            counts[key] = counts.get(key, 0) + 1
    finally:
        for pub in pubs.values():
            pub.undeclare()
        if own:
            session.close()
    return counts
