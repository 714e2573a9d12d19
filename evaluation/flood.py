"""A hostile local client for benchmarks: floods every key the motion process subscribes with malformed
payloads at a set rate, or subscribes and then never returns from its callback (a stalled reader).

``python -m evaluation.flood --connect tcp/127.0.0.1:7447 --rate 10000 --seconds 20``
``python -m evaluation.flood --connect tcp/127.0.0.1:7447 --stall``
"""
from __future__ import annotations

import argparse
import random
import sys
import threading
import time

import zenoh

from common.config.network import ZenohConfig
from common.keys import KeySpace
from common.zenoh_session import open_session

BAD = [b"dance", b"\xff\xfe", b"[" * 3000, b'{"frame": 1e400}', b'{"frame": "x", "stamp": 1}',
       b'{"frame": 1, "stamp": NaN, "found": true}', b"x" * 2000, b"engage now", b"relase"]


def flood(session: zenoh.Session, keys: list[str], rate_hz: float, seconds: float, seed: int) -> int:
    """Put malformed payloads round-robin on ``keys`` at ``rate_hz`` for ``seconds``; the count sent."""
    rng = random.Random(seed)
    pubs = [session.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK) for k in keys]
    start = time.monotonic()
    sent = 0
    while time.monotonic() - start < seconds:
        for _ in range(100):
            pubs[sent % len(pubs)].put(rng.choice(BAD))
            sent += 1
        ahead = start + sent / rate_hz - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)  # pacing the flood to its rate
    return sent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", required=True, help="the motion process's entry endpoint, tcp/127.0.0.1:PORT")
    ap.add_argument("--prefix", default="hubot")
    ap.add_argument("--rate", type=float, default=10_000.0, help="payloads per second, all keys together")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--stall", action="store_true", help="subscribe to the events and state and never return")
    args = ap.parse_args(argv)
    keys = KeySpace(args.prefix)
    session = open_session(ZenohConfig(entry=args.connect))
    if args.stall:
        stop = threading.Event()
        session.declare_subscriber(keys.motion_events, lambda _s: stop.wait())
        session.declare_subscriber(keys.motion_state, lambda _s: stop.wait())
        print("stalled", flush=True)
        stop.wait(args.seconds)
        return 0
    sent = flood(session, [keys.motion_mode, keys.motion_estop, keys.sensing_hand, keys.sensing_human],
                 args.rate, args.seconds, args.seed)
    print(f"sent {sent}", flush=True)
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
