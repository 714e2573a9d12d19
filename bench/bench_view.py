"""E-stop latency with the live viewer: no viewer, ``hubot view`` with a reading client, and with one that stopped
reading (its socket full, the server dropping its oldest data).

Real processes (CAN bridge, motion, the sim with its camera, sensing, ``hubot view``); the clients speak the
Foxglove WebSocket protocol (``tests/tools/foxglove_client.py``) and subscribe to every viewer channel. The
e-stop is put as ``hubot estop engage`` does and timed to the EStop frame on the bus, as in
``bench/bench_estop.py``. Also printed: what the reading client received, and the viewer's own drop count.
Run: ``python bench/bench_view.py [--rounds N]``.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO), str(REPO / "tests"), str(REPO / "tests" / "foundation"), str(REPO / "tests" / "tools")]

from bench.bench_estop import latencies, summary  # noqa: E402
from bench.report import RESULTS_DIR, write_json  # noqa: E402
from foxglove_client import FoxgloveClient  # noqa: E402
from helpers import Proc, free_port, wait_for  # noqa: E402
from hubot.view import topics as t  # noqa: E402
from stack import Stack  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=30)
    args = ap.parse_args()
    result: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        stack = Stack(Path(tmp), motion_args=["--mode", "imitation"], camera=True)
        view = client = stalled = None
        try:
            wait_for(lambda: (m := stack.state("motion")) and m["servos_alive"] > 0, 30, "servos alive")
            result["no viewer"] = summary(latencies(stack, args.rounds))
            port = free_port()
            view = Proc("view", ["-m", "hubot.cli", "view", "--connect", f"tcp/127.0.0.1:{stack.zenoh_port}",
                                 "--set", f"view.port={port}"])
            view.wait_line("hubot view: serving", 60)
            client = FoxgloveClient(f"ws://127.0.0.1:{port}")
            wait_for(lambda: client.advertised(t.CHANNELS), 10, "the channels")
            client.subscribe(list(t.CHANNELS))
            wait_for(lambda: client.received(t.CAMERA), 60, "the first camera frame")
            t0 = time.monotonic()
            result["viewer reading"] = summary(latencies(stack, args.rounds))
            seconds = time.monotonic() - t0
            result["viewer reading"]["camera_fps_received"] = round(len(client.received(t.CAMERA, t0)) / seconds, 1)
            stalled = FoxgloveClient(f"ws://127.0.0.1:{port}", recv_buffer=4096)
            wait_for(lambda: stalled.advertised(t.CHANNELS), 10, "the channels")
            stalled.subscribe(list(t.CHANNELS))
            wait_for(lambda: stalled.received(t.CAMERA), 10, "the stalled client's first frame")
            stalled.stall()
            time.sleep(5.0)  # its buffers fill
            t0 = time.monotonic()
            result["viewer reading + one stalled"] = summary(latencies(stack, args.rounds))
            seconds = time.monotonic() - t0
            result["viewer reading + one stalled"]["camera_fps_received"] = round(
                len(client.received(t.CAMERA, t0)) / seconds, 1)
            result["viewer reading + one stalled"]["view_alive"] = view.proc.poll() is None
        finally:
            for c in (client, stalled):
                if c is not None:
                    c.close()
            if view is not None:
                view.interrupt()
            stack.close()
    print(f"\n{'condition (e-stop put -> EStop frame)':<40}{'p50 ms':>8}{'p99 ms':>8}{'max ms':>8}{'n':>5}"
          f"{'camera fps to the reader':>26}")
    for name, r in result.items():
        print(f"{name:<40}{r['p50_ms']:>8}{r['p99_ms']:>8}{r['max_ms']:>8}{r['n']:>5}"
              f"{r.get('camera_fps_received', '-'):>26}")
    write_json(RESULTS_DIR / "view.json", result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
