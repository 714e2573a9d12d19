"""Servo hold time after ``kill -9`` of the motion process, and the measured CAN load.

Real processes (CAN bridge, sim, motion) on loopback; each round kills the motion process
and times, per servo, its last JointCommand to its first JointState with the hold flag, as
seen by a monitor on the bus (which includes the bridge's delivery), and as the servo's own
clock saw it (last command received to hold). Run: ``python bench/bench_watchdog.py [--rounds N]``.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO), str(REPO / "tests"), str(REPO / "tests" / "foundation")]

from common.can import protocol as proto  # noqa: E402
from common.joints import JOINTS, WHEELS  # noqa: E402
from helpers import wait_for  # noqa: E402
from stack import Stack  # noqa: E402
from test_failures import hold_latencies  # noqa: E402
from bench.report import write_json  # noqa: E402


def one_round(tmp: Path) -> tuple[list[float], dict[str, float]]:
    stack = Stack(tmp, motion_args=["--diagnostic", "wave"])
    try:
        wait_for(lambda: len({f.node_id for _, f in stack.monitor.decoded() if isinstance(f, proto.JointCommandFrame)})
                 == len(JOINTS), 30, "commands for every joint")
        t0 = time.monotonic()
        time.sleep(2.0)
        window = stack.monitor.decoded(t0)
        span = window[-1][0] - window[0][0]
        rates = {kind: sum(1 for _, f in window if type(f).__name__ == kind) / span
                 for kind in ("JointCommandFrame", "WheelCommandFrame", "JointStateFrame", "WheelStateFrame",
                              "HeartbeatFrame", "EStopFrame")}
        stack.procs["motion"].kill9()
        wait_for(lambda: len(hold_latencies(stack.monitor.decoded())) == len(JOINTS), 10, "every servo to hold")
        servo_side = [s["hold_after_ms"] for s in stack.state("sim")["servos"].values()]
        return [v * 1000 for v in hold_latencies(stack.monitor.decoded()).values()], servo_side, rates
    finally:
        stack.close()


def summary(values: list[float]) -> dict[str, float]:
    ordered = sorted(values)
    return {"min": ordered[0], "median": statistics.median(ordered), "p95": ordered[int(0.95 * (len(ordered) - 1))],
            "max": ordered[-1]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="one round")
    parser.add_argument("--out", default=str(REPO / "bench" / "results" / "watchdog.json"))
    args = parser.parse_args()
    if args.quick:
        args.rounds = 1
    holds, servo_holds, rates = [], [], []
    for i in range(args.rounds):
        with tempfile.TemporaryDirectory() as tmp:
            h, sh, r = one_round(Path(tmp))
        holds += h
        servo_holds += sh
        rates.append(r)
        print(f"round {i + 1}: worst hold {max(h):.1f} ms on the bus, {max(sh):.1f} ms on the servos' clock", flush=True)
    fps = {k: statistics.mean(r[k] for r in rates) for k in rates[0]}
    total = sum(fps.values())
    load = total * 135 / 1_000_000
    result = {
        "rounds": args.rounds, "servos": len(JOINTS), "wheels": len(WHEELS),
        "hold_ms": summary(holds), "servo_hold_ms": summary(servo_holds),
        "frames_per_s": fps, "frames_per_s_total": total, "bus_load_at_1mbit": load,
    }
    print("\n| measure | value |\n|---|---|")
    for k, v in result["hold_ms"].items():
        print(f"| hold after kill -9, bus monitor, {k} | {v:.1f} ms |")
    for k, v in result["servo_hold_ms"].items():
        print(f"| hold after kill -9, servo's clock, {k} | {v:.1f} ms |")
    for k, v in fps.items():
        print(f"| {k} rate | {v:.0f} /s |")
    print(f"| total | {total:.0f} frames/s = {load:.1%} of a 1 Mbit/s bus (worst-case 135-bit frames) |")
    write_json(args.out, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
