"""E-stop latency and the command stream under load: an e-stop put -> the EStop frame on the bus (p50,
p99), quiet and under a flood of 10^4 malformed payloads per second on every key the motion process
subscribes plus a stalled subscriber of its events and state; and, under the same flood, watchdog
holds and the longest gap between the driver's command cycles.

Real processes (CAN bridge, sim without camera, motion; the flooder and the stalled reader are their
own processes, ``evaluation/flood.py``). The put uses express, real-time priority and blocking
congestion control, as ``hubot estop engage`` does. Run: ``python bench/bench_estop.py [--rounds N]``.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zenoh

REPO = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO), str(REPO / "tests"), str(REPO / "tests" / "foundation")]

from common.can import protocol as proto  # noqa: E402
from helpers import wait_for  # noqa: E402
from stack import Stack  # noqa: E402
from bench.report import RESULTS_DIR, percentile, write_json  # noqa: E402

FLOOD_RATE = 10_000


def engage_latency_ms(stack) -> float:
    """Put ``engage``; the time until the monitor sees the EStop engage frame."""
    t0 = time.monotonic()
    stack.session.put(stack.keys.motion_estop, b"engage", priority=zenoh.Priority.REAL_TIME, express=True,
                      congestion_control=zenoh.CongestionControl.BLOCK)
    t1 = stack.monitor.wait_first(lambda _t, f: isinstance(f, proto.EStopFrame) and f.engage, t0, 10,
                                  "the EStop frame")
    return (t1 - t0) * 1000


def release(stack) -> None:
    stack.session.put(stack.keys.motion_estop, b"release", congestion_control=zenoh.CongestionControl.BLOCK)
    wait_for(lambda: stack.state("motion")["estop"] is False, 10, "the release")


def latencies(stack, rounds: int) -> list[float]:
    out = []
    for _ in range(rounds):
        time.sleep(0.3)  # let the command stream run between e-stops
        out.append(engage_latency_ms(stack))
        release(stack)
    return out


def stream_health(stack, seconds: float) -> dict:
    """Over ``seconds``: watchdog holds seen on the bus and the longest gap between command cycles."""
    time.sleep(1.0)  # after the last release the servos hold until the stream resumes: not a flood's doing
    t0 = time.monotonic()
    time.sleep(seconds)  # the measurement window
    frames = stack.monitor.decoded(t0)
    holds = sum(1 for _, f in frames if isinstance(f, proto.JointStateFrame) and f.watchdog_hold and not f.estop_latched)
    times = [t for t, f in frames if isinstance(f, proto.JointCommandFrame) and f.node_id == 3]
    gaps = [b - a for a, b in zip(times, times[1:])]
    loop = stack.state("motion")["bus"]["command_loop"]  # motion's own last 1000 ticks: the same 10 s
    return {"watchdog_hold_frames": holds, "max_command_gap_ms": round(max(gaps) * 1000, 1) if gaps else None,
            "command_rate_hz": round(len(times) / seconds, 1), "motion_loop_gap_ms_max": loop["gap_ms_max"],
            "motion_loop_gap_ms_p99": loop["gap_ms_p99"]}


def summary(values: list[float]) -> dict:
    ordered = sorted(values)
    return {"p50_ms": round(statistics.median(ordered), 2),
            "p99_ms": round(percentile(ordered, 0.99), 2),
            "max_ms": round(ordered[-1], 2), "n": len(ordered)}


def helper(stack, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "evaluation.flood", "--connect",
                             f"tcp/127.0.0.1:{stack.zenoh_port}", *args], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=40)
    ap.add_argument("--quick", action="store_true", help="10 rounds")
    args = ap.parse_args()
    rounds = 10 if args.quick else args.rounds
    result: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        stack = Stack(Path(tmp), motion_args=["--mode", "imitation"])
        procs: list[subprocess.Popen] = []
        try:
            wait_for(lambda: (m := stack.state("motion")) and m["servos_alive"] > 0, 30, "servos alive")
            result["quiet"] = summary(latencies(stack, rounds)) | stream_health(stack, 3.0)
            stall = helper(stack, "--stall", "--seconds", "600")
            procs.append(stall)
            assert stall.stdout.readline().strip() == "stalled"
            duration = rounds * 0.6 + 20
            procs.append(helper(stack, "--rate", str(FLOOD_RATE), "--seconds", str(duration)))
            time.sleep(2.0)  # the flood reaches full rate
            result["flood"] = summary(latencies(stack, rounds)) | stream_health(stack, 10.0)
            result["flood"]["motion_alive"] = stack.procs["motion"].proc.poll() is None
        finally:
            for p in procs:
                p.kill()
                p.wait(10)
            stack.close()
    print(f"\n{'condition':<34}{'p50 ms':>8}{'p99 ms':>8}{'max ms':>8}{'holds':>7}{'max gap ms':>12}"
          f"{'in motion':>11}")
    for name, label in (("quiet", "quiet"), ("flood", f"flood {FLOOD_RATE}/s on 4 keys + stalled reader")):
        r = result[name]
        print(f"{label:<34}{r['p50_ms']:>8}{r['p99_ms']:>8}{r['max_ms']:>8}{r['watchdog_hold_frames']:>7}"
              f"{r['max_command_gap_ms']:>12}{r['motion_loop_gap_ms_max']:>11}")
    write_json(RESULTS_DIR / "estop.json", result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
