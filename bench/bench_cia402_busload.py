"""CAN load of 12 CiA 402 joint drives at the command rate: SYNC, RPDO, TPDOs and heartbeats, counted on the bus.

In process on python-can's virtual bus: the master (``common/can/cia402/master.py``) runs the
sim's drives (``sim/cia402_drive.py``); a listener counts every frame by kind for a window after
start-up and adds up its bit time at 1 Mbit/s: classic 11-bit frames, worst-case bit stuffing
(47 + 8n bits + floor((34 + 8n - 1) / 4) stuff bits for n data bytes; 135 bits at n = 8).
Run: ``python bench/bench_cia402_busload.py [--seconds S] [--rate HZ] [--velocity-every N] [--quick]``.
"""
from __future__ import annotations

import argparse
import sys
import threading
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO)]

import can  # noqa: E402

from bench.report import write_json  # noqa: E402
from common.can.cia402 import objects as ob  # noqa: E402
from common.can.cia402.master import Cia402Master  # noqa: E402
from common.can.io import Receiver  # noqa: E402
from common.config.cia402 import Cia402Config  # noqa: E402
from sim.cia402_drive import Cia402DriveBank  # noqa: E402

BITRATE = 1_000_000


def frame_bits(data_bytes: int) -> int:
    """Bit time of a classic base-format frame with worst-case stuffing (interframe space included)."""
    return 47 + 8 * data_bytes + (34 + 8 * data_bytes - 1) // 4


def kind(msg: can.Message, master_id: int) -> str:
    cid = msg.arbitration_id
    if cid == ob.SYNC_ID:
        return "SYNC"
    if cid == ob.HEARTBEAT_BASE + master_id:
        return "heartbeat (master)"
    for base, name in ((ob.TPDO1_BASE, "TPDO1 statusword + position"), (ob.TPDO2_BASE, "TPDO2 velocity"),
                       (ob.RPDO1_BASE, "RPDO1 controlword + target"), (ob.HEARTBEAT_BASE, "heartbeat (drives)"),
                       (ob.EMCY_BASE, "EMCY"), (ob.SDO_TX_BASE, "SDO"), (ob.SDO_RX_BASE, "SDO")):
        if base < cid <= base + 0x7F:
            return name
    return "NMT" if cid == ob.NMT_ID else "other"


def run(seconds: float, cfg: Cia402Config) -> dict:
    channel = "bench-cia402"
    master_bus, drive_bus, listen_bus = (can.Bus(interface="virtual", channel=channel) for _ in range(3))
    bank = Cia402DriveBank(drive_bus, cfg.counts_per_rad, now_s=time.monotonic())
    counting = threading.Event()
    frames: Counter[str] = Counter()
    bits: Counter[str] = Counter()

    def count(msg: can.Message, now_s: float) -> None:
        if counting.is_set():
            k = kind(msg, cfg.master_node_id)
            frames[k] += 1
            bits[k] += frame_bits(len(msg.data))

    listener = Receiver(listen_bus, count, "bench-listener")
    drive_rx = Receiver(drive_bus, bank.handle, "bench-drives")
    stop = threading.Event()

    def drive_loop() -> None:  # the sim's loop: 240 Hz, the joints at their set-points
        positions = bank.setpoints()[0]
        while not stop.wait(1 / 240):
            bank.tick(time.monotonic(), positions)
            positions = bank.setpoints()[0]

    ticker = threading.Thread(target=drive_loop, name="bench-drive-tick", daemon=True)
    ticker.start()
    master = Cia402Master(master_bus, cfg)
    try:
        master.start()
        cycles0 = master.cycles
        t0 = time.monotonic()
        counting.set()
        while time.monotonic() - t0 < seconds:
            master.set_targets({"r_elbow": 1.0 if int(time.monotonic() - t0) % 2 else 0.3})
            time.sleep(1 / cfg.sync_rate_hz)
        counting.clear()
        span = time.monotonic() - t0
        cycles = master.cycles - cycles0
    finally:
        master.close()
        stop.set()
        ticker.join(2)
        drive_rx.stop()
        listener.stop()
        bank.close()
        for bus in (master_bus, drive_bus, listen_bus):
            bus.shutdown()
    per_s = {k: v / span for k, v in sorted(frames.items())}
    bits_per_s = {k: v / span for k, v in sorted(bits.items())}
    # The same figures at the exact command rate, had every cycle run on time (a loaded machine runs late).
    ideal = 12 * cfg.sync_rate_hz * (frame_bits(6) + frame_bits(6) / cfg.position_every_n_sync
                                      + frame_bits(4) / cfg.velocity_every_n_sync) \
        + cfg.sync_rate_hz * frame_bits(0) + 1000 / cfg.master_heartbeat_ms * frame_bits(1) \
        + 12 * 1000 / cfg.drive_heartbeat_ms * frame_bits(1)
    return {"seconds": span, "sync_rate_hz": cfg.sync_rate_hz, "cycles_per_s": cycles / span,
            "velocity_every_n_sync": cfg.velocity_every_n_sync, "frames_per_s": per_s,
            "frames_per_s_total": sum(per_s.values()), "bits_per_s": bits_per_s,
            "bus_load_measured": sum(bits_per_s.values()) / BITRATE, "bus_load_at_exact_rate": ideal / BITRATE}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="counting window after start-up")
    parser.add_argument("--rate", type=float, default=100.0, help="SYNC / command rate (Hz)")
    parser.add_argument("--velocity-every", type=int, default=Cia402Config().velocity_every_n_sync,
                        help="TPDO2 (velocity) on every n-th SYNC (default: cia402.velocity_every_n_sync)")
    parser.add_argument("--quick", action="store_true", help="a 2 s window")
    parser.add_argument("--out", default=str(REPO / "bench" / "results" / "cia402_busload.json"))
    args = parser.parse_args()
    if args.quick:
        args.seconds = 2.0
    cfg = Cia402Config(sync_rate_hz=args.rate, velocity_every_n_sync=args.velocity_every)
    r = run(args.seconds, cfg)
    print(f"\n12 joint drives, SYNC {r['sync_rate_hz']:.0f} Hz ({r['cycles_per_s']:.1f} cycles/s ran), TPDO2 every "
          f"{r['velocity_every_n_sync']} SYNC, {r['seconds']:.1f} s counted\n")
    print("| traffic | frames/s | bits/frame (worst case) | kbit/s |\n|---|---|---|---|")
    for k, fps in r["frames_per_s"].items():
        print(f"| {k} | {fps:,.0f} | {r['bits_per_s'][k] / fps:.0f} | {r['bits_per_s'][k] / 1000:.0f} |")
    print(f"| **total** | **{r['frames_per_s_total']:,.0f}** | | **{sum(r['bits_per_s'].values()) / 1000:.0f}** |")
    print(f"\nbus load at 1 Mbit/s, worst-case stuffing: {r['bus_load_measured']:.1%} measured, "
          f"{r['bus_load_at_exact_rate']:.1%} at exactly {r['sync_rate_hz']:.0f} Hz")
    write_json(args.out, r)
    return 0


if __name__ == "__main__":
    sys.exit(main())
