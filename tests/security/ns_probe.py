"""A watcher run inside a network namespace: prints every motion event and, every 0.3 s, the motion state.

Lines: ``EVENT {json}`` and ``STATE {json}`` (the state with ``hand_samples``, the count of
hubot/sensing/hand samples this session has received). Stops on SIGINT/SIGTERM.
"""
from __future__ import annotations

import json
import signal
import sys
import threading

from common.config import load_config
from common.zenoh_session import get_one, open_session


_OUT = threading.Lock()


def emit(kind: str, text: str) -> None:
    """One whole line: events (a Zenoh thread) and states (the main loop) must not interleave within a line."""
    with _OUT:
        sys.stdout.write(f"{kind} {text}\n")
        sys.stdout.flush()


def main(argv: list[str]) -> int:
    cfg = load_config(environ={}, overrides=argv)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    session = open_session(cfg.zenoh, connect_timeout_s=30)
    hands = [0]

    def on_hand(_sample) -> None:
        hands[0] += 1

    prefix = cfg.zenoh.prefix
    subs = [session.declare_subscriber(f"{prefix}/motion/events",
                                       lambda s: emit("EVENT", s.payload.to_bytes().decode())),
            session.declare_subscriber(f"{prefix}/sensing/hand", on_hand)]
    emit("PROBE", "up")
    while not stop.wait(0.3):
        payload = get_one(session, f"{prefix}/motion/state", timeout_s=1.0)
        if payload is not None:
            state = json.loads(payload)
            state["hand_samples"] = hands[0]
            emit("STATE", json.dumps(state))
    for s in subs:
        s.undeclare()
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
