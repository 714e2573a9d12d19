"""Zenoh peer-loss detection and reconnection with the project's session settings.

A peer subprocess connects to an entry session held by this process and declares a
liveliness token. Measured: how long until the token is seen gone after ``kill -9``
(socket closes) and after ``SIGSTOP`` (a hung peer: only the lease notices), and how
long a connecting peer takes to come back after the entry is closed and reopened.
Run: ``python bench/bench_zenoh.py [--rounds N]``.
"""
from __future__ import annotations

import argparse
import os
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import zenoh

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from common.config import load_config  # noqa: E402
from common.zenoh_session import open_session  # noqa: E402
from bench.report import write_json  # noqa: E402

PEER = """
import sys, time
from common.config import load_config
from common.zenoh_session import open_session
cfg = load_config(overrides=[f'zenoh.entry="{sys.argv[1]}"'], environ={})
s = open_session(cfg.zenoh)
t = s.liveliness().declare_token("bench/alive/peer")
print("up", flush=True)
time.sleep(3600)
"""


class Watch:
    """Liveliness PUT/DELETE events with their monotonic times."""

    def __init__(self, session: zenoh.Session) -> None:
        self.events: list[tuple[float, str]] = []
        self.cond = threading.Condition()
        self.sub = session.liveliness().declare_subscriber("bench/alive/peer", self._on, history=True)

    def _on(self, sample: zenoh.Sample) -> None:
        with self.cond:
            self.events.append((time.monotonic(), "put" if sample.kind == zenoh.SampleKind.PUT else "delete"))
            self.cond.notify_all()

    def wait(self, kind: str, after_s: float, timeout_s: float = 30.0) -> float:
        end = time.monotonic() + timeout_s
        with self.cond:
            while True:
                hit = next((t for t, k in self.events if k == kind and t >= after_s), None)
                if hit is not None:
                    return hit
                left = end - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"no liveliness {kind} within {timeout_s} s")
                self.cond.wait(left)


def start_peer(entry: str) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-c", PEER, entry], stdout=subprocess.PIPE, text=True, cwd=REPO,
                         env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert p.stdout.readline().strip() == "up"
    return p


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="two rounds")
    parser.add_argument("--out", default=str(REPO / "bench" / "results" / "zenoh.json"))
    args = parser.parse_args()
    rounds = 2 if args.quick else args.rounds
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cfg = load_config(overrides=[f'zenoh.entry="tcp/127.0.0.1:{port}"'], environ={})
    res: dict[str, list[float]] = {"kill9_ms": [], "sigstop_ms": [], "reconnect_ms": []}
    for _ in range(rounds):
        entry = open_session(cfg.zenoh, role="listen")
        watch = Watch(entry)
        # kill -9: the socket closes at once.
        peer = start_peer(cfg.zenoh.entry)
        watch.wait("put", 0)
        t0 = time.monotonic()
        peer.kill()
        res["kill9_ms"].append((watch.wait("delete", t0) - t0) * 1000)
        peer.wait()
        # SIGSTOP: the peer hangs with its socket open; only the lease notices.
        peer = start_peer(cfg.zenoh.entry)
        t_up = watch.wait("put", time.monotonic() - 5)
        t0 = time.monotonic()
        peer.send_signal(signal.SIGSTOP)
        res["sigstop_ms"].append((watch.wait("delete", max(t0, t_up)) - t0) * 1000)
        peer.send_signal(signal.SIGCONT)
        peer.kill()
        peer.wait()
        # The entry goes away and comes back: the connecting peer's retry finds it again.
        peer = start_peer(cfg.zenoh.entry)
        watch.wait("put", time.monotonic() - 5)
        watch.sub.undeclare()
        entry.close()
        t0 = time.monotonic()
        entry = open_session(cfg.zenoh, role="listen")
        watch = Watch(entry)
        res["reconnect_ms"].append((watch.wait("put", 0) - t0) * 1000)
        peer.kill()
        peer.wait()
        watch.sub.undeclare()
        entry.close()
    summary = {k: {"median": statistics.median(v), "max": max(v), "all": v} for k, v in res.items()}
    print(f"\nZenoh with lease {cfg.zenoh.lease_ms} ms, retry {cfg.zenoh.retry_period_ms}-{cfg.zenoh.retry_period_max_ms} ms, "
          f"{rounds} rounds\n\n| event | median | max |\n|---|---|---|")
    names = {"kill9_ms": "peer killed (-9) seen gone", "sigstop_ms": "peer hung (SIGSTOP) seen gone",
             "reconnect_ms": "entry reopened -> peer back"}
    for k, v in summary.items():
        print(f"| {names[k]} | {v['median']:.0f} ms | {v['max']:.0f} ms |")
    write_json(args.out, summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
