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

import struct  # noqa: E402

from common.can import protocol as proto  # noqa: E402
from common.can.cia402 import objects as ob  # noqa: E402
from common.can.cia402.states import State, decode_statusword  # noqa: E402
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


def service(m) -> str:
    """The frame's kind on a CiA 402 bus: a CANopen service, or the Hubot frame it decodes to."""
    cid = m.arbitration_id
    if cid in proto.WHEEL_FRAME_IDS:
        return type(proto.decode(m)).__name__
    for base, name in ((ob.HEARTBEAT_BASE, "heartbeat"), (ob.SDO_RX_BASE, "SDO"), (ob.SDO_TX_BASE, "SDO"),
                       (ob.TPDO2_BASE, "TPDO2"), (ob.RPDO1_BASE, "RPDO1"), (ob.TPDO1_BASE, "TPDO1")):
        if base < cid <= base + 0x7F:
            return name
    return {ob.SYNC_ID: "SYNC", ob.NMT_ID: "NMT"}.get(cid, "EMCY" if ob.EMCY_BASE < cid <= ob.EMCY_BASE + 0x7F else "other")


def one_round_cia402(tmp: Path) -> tuple[list[float], list[float], dict[str, float]]:
    stack = Stack(tmp, motion_args=["--diagnostic", "wave"], extra=["--set", "can.protocol=cia402"])
    try:
        wait_for(lambda: (m := stack.state("motion")) and all(j.get("drive_state") == State.OPERATION_ENABLED.value
                                                              for j in m["joints"].values()), 60, "drives enabled")
        t0 = time.monotonic()
        time.sleep(2.0)
        window = stack.monitor.snapshot(t0)
        span = window[-1][0] - window[0][0]
        rates: dict[str, float] = {}
        for _, m in window:
            rates[service(m)] = rates.get(service(m), 0.0) + 1.0 / span
        stack.procs["motion"].kill9()

        def stops() -> dict[int, float]:
            frames = stack.monitor.snapshot(t0)
            last_hb = max(t for t, m in frames if m.arbitration_id == ob.HEARTBEAT_BASE + stack.cfg.cia402.master_node_id)
            out = {}
            for t, m in frames:
                n = m.arbitration_id - ob.TPDO1_BASE
                if t > last_hb and 1 <= n <= len(JOINTS) and n not in out and len(m.data) == 6 and \
                        decode_statusword(struct.unpack_from("<H", m.data)[0]) is State.QUICK_STOP_ACTIVE:
                    out[n] = (t - last_hb) * 1000
            return out
        wait_for(lambda: len(stops()) == len(JOINTS), 10, "every drive in Quick Stop Active")
        drive_side = [s["lost_after_ms"] for s in stack.state("sim")["servos"].values() if "lost_after_ms" in s]
        return list(stops().values()), drive_side, rates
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
    parser.add_argument("--protocol", choices=("hubot", "cia402"), default="hubot", help="can.protocol of the stack")
    parser.add_argument("--out", default=None, help="JSON results (default bench/results/watchdog[_cia402].json)")
    args = parser.parse_args()
    if args.out is None:
        args.out = str(REPO / "bench" / "results" / ("watchdog.json" if args.protocol == "hubot" else "watchdog_cia402.json"))
    if args.quick:
        args.rounds = 1
    holds, servo_holds, rates = [], [], []
    for i in range(args.rounds):
        with tempfile.TemporaryDirectory() as tmp:
            h, sh, r = (one_round if args.protocol == "hubot" else one_round_cia402)(Path(tmp))
        holds += h
        servo_holds += sh
        rates.append(r)
        print(f"round {i + 1}: worst hold {max(h):.1f} ms on the bus, {max(sh):.1f} ms on the servos' clock", flush=True)
    fps = {k: statistics.mean(r[k] for r in rates) for k in rates[0]}
    total = sum(fps.values())
    load = total * 135 / 1_000_000
    result = {
        "protocol": args.protocol, "rounds": args.rounds, "servos": len(JOINTS), "wheels": len(WHEELS),
        "hold_ms": summary(holds), "servo_hold_ms": summary(servo_holds),
        "frames_per_s": fps, "frames_per_s_total": total, "bus_load_at_1mbit": load,
    }
    what = "hold" if args.protocol == "hubot" else "quick stop (from the master's last heartbeat)"
    print(f"\ncan.protocol = {args.protocol}\n| measure | value |\n|---|---|")
    for k, v in result["hold_ms"].items():
        print(f"| {what} after kill -9, bus monitor, {k} | {v:.1f} ms |")
    for k, v in result["servo_hold_ms"].items():
        print(f"| {what} after kill -9, servo's clock, {k} | {v:.1f} ms |")
    for k, v in fps.items():
        print(f"| {k} rate | {v:.0f} /s |")
    print(f"| total | {total:.0f} frames/s = {load:.1%} of a 1 Mbit/s bus (worst-case 135-bit frames) |")
    write_json(args.out, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
