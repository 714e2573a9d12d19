"""E-stop latency and the command stream under load: an e-stop put -> the EStop frame on the bus (p50,
p99), quiet and under a flood of 10^4 malformed payloads per second on every key the motion process
subscribes plus a stalled subscriber of its events and state; and, under the same flood, watchdog
holds and the longest gap between the driver's command cycles.

Real processes (CAN bridge, sim without camera, motion; the flooder and the stalled reader are their
own processes, ``evaluation/flood.py``). The put uses express, real-time priority and blocking
congestion control, as ``hubot estop engage`` does. With ``--protocol cia402`` the joints are CiA 402
drives and the latency is to the first Quick Stop controlword (RPDO1) on the bus; holds are TPDO1s of
drives not in Operation Enabled. Run: ``python bench/bench_estop.py [--rounds N] [--protocol cia402]``.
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

import struct  # noqa: E402

from common.can import protocol as proto  # noqa: E402
from common.can.cia402 import objects as ob  # noqa: E402
from common.can.cia402.states import Command, State, controlword, decode_statusword  # noqa: E402
from helpers import wait_for  # noqa: E402
from stack import Stack  # noqa: E402
from bench.report import RESULTS_DIR, percentile, write_json  # noqa: E402

FLOOD_RATE = 10_000
QUICK_STOP_CW = controlword(Command.QUICK_STOP)
PITCH = 3


def is_rpdo1(m, node: int | None = None) -> bool:
    n = m.arbitration_id - ob.RPDO1_BASE
    return (1 <= n <= 12 if node is None else n == node) and len(m.data) == 6


def engage_latency_ms(stack, protocol: str) -> float:
    """Put ``engage``; the time until the monitor sees the EStop engage frame (CiA 402: a Quick Stop controlword)."""
    t0 = time.monotonic()
    stack.session.put(stack.keys.motion_estop, b"engage", priority=zenoh.Priority.REAL_TIME, express=True,
                      congestion_control=zenoh.CongestionControl.BLOCK)
    if protocol == "cia402":
        t1 = stack.monitor.wait_first(lambda _t, m: is_rpdo1(m) and struct.unpack_from("<H", m.data)[0] == QUICK_STOP_CW,
                                      t0, 10, "a Quick Stop controlword", raw=True)
    else:
        t1 = stack.monitor.wait_first(lambda _t, f: isinstance(f, proto.EStopFrame) and f.engage, t0, 10,
                                      "the EStop frame")
    return (t1 - t0) * 1000


def release(stack) -> None:
    stack.session.put(stack.keys.motion_estop, b"release", congestion_control=zenoh.CongestionControl.BLOCK)
    wait_for(lambda: stack.state("motion")["estop"] is False, 10, "the release")


def latencies(stack, rounds: int, protocol: str) -> list[float]:
    out = []
    for _ in range(rounds):
        time.sleep(0.3 if protocol == "hubot" else 1.0)  # the stream runs between e-stops (drives re-enable at rest)
        out.append(engage_latency_ms(stack, protocol))
        release(stack)
    return out


def stream_health(stack, seconds: float, protocol: str) -> dict:
    """Over ``seconds``: watchdog holds seen on the bus and the longest gap between command cycles."""
    time.sleep(1.0 if protocol == "hubot" else 2.0)  # after the last release: the servos hold until the stream resumes
    t0 = time.monotonic()
    time.sleep(seconds)  # the measurement window
    if protocol == "cia402":
        raw = stack.monitor.snapshot(t0)
        holds = sum(1 for _, m in raw if ob.TPDO1_BASE < m.arbitration_id <= ob.TPDO1_BASE + 12 and len(m.data) == 6
                    and decode_statusword(struct.unpack_from("<H", m.data)[0]) is not State.OPERATION_ENABLED)
        times = [t for t, m in raw if is_rpdo1(m, PITCH)]
    else:
        frames = stack.monitor.decoded(t0)
        holds = sum(1 for _, f in frames if isinstance(f, proto.JointStateFrame) and f.watchdog_hold
                    and not f.estop_latched)
        times = [t for t, f in frames if isinstance(f, proto.JointCommandFrame) and f.node_id == PITCH]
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
    ap.add_argument("--protocol", choices=("hubot", "cia402"), default="hubot", help="can.protocol of the stack")
    args = ap.parse_args()
    rounds = 10 if args.quick else args.rounds
    result: dict = {"protocol": args.protocol}
    with tempfile.TemporaryDirectory() as tmp:
        stack = Stack(Path(tmp), motion_args=["--mode", "imitation"],
                      extra=["--set", f"can.protocol={args.protocol}"])
        procs: list[subprocess.Popen] = []
        try:
            wait_for(lambda: (m := stack.state("motion")) and m["servos_alive"] > 0, 30, "servos alive")
            if args.protocol == "cia402":
                wait_for(lambda: all(j.get("drive_state") == State.OPERATION_ENABLED.value
                                     for j in stack.state("motion")["joints"].values()), 60, "drives enabled")
            result["quiet"] = summary(latencies(stack, rounds, args.protocol)) | stream_health(stack, 3.0, args.protocol)
            stall = helper(stack, "--stall", "--seconds", "600")
            procs.append(stall)
            assert stall.stdout.readline().strip() == "stalled"
            duration = rounds * (0.6 if args.protocol == "hubot" else 1.5) + 25
            procs.append(helper(stack, "--rate", str(FLOOD_RATE), "--seconds", str(duration)))
            time.sleep(2.0)  # the flood reaches full rate
            result["flood"] = summary(latencies(stack, rounds, args.protocol)) | stream_health(stack, 10.0, args.protocol)
            result["flood"]["motion_alive"] = stack.procs["motion"].proc.poll() is None
        finally:
            for p in procs:
                p.kill()
                p.wait(10)
            stack.close()
    print(f"\ncan.protocol = {args.protocol}\n{'condition':<34}{'p50 ms':>8}{'p99 ms':>8}{'max ms':>8}{'holds':>7}{'max gap ms':>12}"
          f"{'in motion':>11}")
    for name, label in (("quiet", "quiet"), ("flood", f"flood {FLOOD_RATE}/s on 4 keys + stalled reader")):
        r = result[name]
        print(f"{label:<34}{r['p50_ms']:>8}{r['p99_ms']:>8}{r['max_ms']:>8}{r['watchdog_hold_frames']:>7}"
              f"{r['max_command_gap_ms']:>12}{r['motion_loop_gap_ms_max']:>11}")
    write_json(RESULTS_DIR / ("estop.json" if args.protocol == "hubot" else f"estop_{args.protocol}.json"), result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
