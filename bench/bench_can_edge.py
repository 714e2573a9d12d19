"""Cost of the CAN edge per frame and per command cycle: how big a flood the servo bank and the driver absorb.

In process, no bus: each row times ``handle`` on one kind of frame (seeded), and the
driver's command cycle with every servo streaming. The frame budget of one core follows.
Run: ``python bench/bench_can_edge.py [--frames N]``.
"""
from __future__ import annotations

import argparse
import random
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO), str(REPO / "tests"), str(REPO / "tests" / "foundation")]

import can  # noqa: E402

from bench.report import write_json  # noqa: E402
from common.can import protocol as proto  # noqa: E402
from common.config import load_config  # noqa: E402
from common.joints import JOINTS, WHEELS  # noqa: E402
from motion_cpu.actuation.servo_driver import ServoDriver  # noqa: E402
from sim.servo_bank import ServoBank  # noqa: E402
from test_can_edge import forged_controller_frame, forged_feedback_frame, malformed  # noqa: E402

S = 0x1357


def per_frame_us(handle, frames: list[can.Message]) -> float:
    t0 = time.perf_counter()
    for i, m in enumerate(frames):
        handle(m, 100.0 + i * 1e-4)
    return (time.perf_counter() - t0) / len(frames) * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20_000)
    parser.add_argument("--out", default=str(REPO / "bench" / "results" / "can_edge.json"))
    args = parser.parse_args()
    rng = random.Random(5)
    n = args.frames
    kinds = {
        "valid JointCommand (controller session)": [proto.encode_command(3, rng.uniform(0, 1), 2.0, i, session=S)
                                                    for i in range(n)],
        "malformed": [malformed(rng) for _ in range(n)],
        "forged command / release (wrong session)": [forged_controller_frame(rng) for _ in range(n)],
        "forged JointState / heartbeat": [forged_feedback_frame(rng) for _ in range(n)],
    }
    cfg = load_config(environ={}).can
    rows = {}
    for kind, frames in kinds.items():
        bank = ServoBank(cfg.watchdog_timeout_ms / 1000)
        bank.handle(proto.encode_command(3, 0.5, 2.0, 0, session=S), 99.0)  # the controller owns the bank
        bus = can.Bus(interface="virtual", channel="bench-can-edge")
        driver = ServoDriver(bus, cfg, lambda now: {})
        try:
            rows[kind] = {"bank_us": per_frame_us(bank.handle, frames), "driver_us": per_frame_us(driver.handle, frames)}
        finally:
            bus.shutdown()
    # The driver's cycle with all 14 nodes live and streaming.
    bus = can.Bus(interface="virtual", channel="bench-can-edge-cycle")
    driver = ServoDriver(bus, cfg, lambda now: {"r_elbow": 1.0, "r_wheel": 1.0})
    try:
        t = 100.0
        for k in range(5):
            for j in (*JOINTS, *WHEELS):
                state = (proto.encode_wheel_state(j.node_id, 0.0, watchdog_hold=False, estop_latched=False, clamped=False,
                                                  counter=k) if j in WHEELS else
                         proto.encode_state(j.node_id, 0.3 if "elbow" in j.name else 0.0, 0.0, watchdog_hold=False,
                                            estop_latched=False, clamped=False, counter=k))
                driver.handle(state, t)
                driver.handle(proto.encode_heartbeat(j.node_id, proto.HB_OPERATIONAL, k), t)
            driver.step(t, 0.01)
            t += 0.01
        cycles = 2000
        t0 = time.perf_counter()
        for _ in range(cycles):
            driver.step(t, 0.01)
        cycle_us = (time.perf_counter() - t0) / cycles * 1e6
    finally:
        bus.shutdown()
    print("\n| frame kind | servo bank, us/frame | driver, us/frame |\n|---|---|---|")
    for kind, r in rows.items():
        print(f"| {kind} | {r['bank_us']:.1f} | {r['driver_us']:.1f} |")
    worst = max(r["driver_us"] for r in rows.values())
    print(f"\ndriver command cycle, 14 nodes streaming: {cycle_us:.0f} us "
          f"({cycle_us * cfg.command_rate_hz / 1e4:.1f}% of a core at {cfg.command_rate_hz:.0f} Hz)")
    print(f"one core absorbs about {1e6 / worst:,.0f} hostile frames/s in the driver "
          f"(a 1 Mbit/s bus carries at most ~7,400 frames/s)")
    write_json(args.out, {"frames_per_kind": n, "per_frame_us": rows, "driver_cycle_us": cycle_us,
                          "driver_frames_per_core_s": 1e6 / worst})
    return 0


if __name__ == "__main__":
    sys.exit(main())
