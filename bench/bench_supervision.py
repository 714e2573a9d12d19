"""How fast ``hubot up`` brings a killed or hung child back, per process.

One ``hubot up`` (bridge, motion, sim, sensing; no camera, the wave diagnostic); each round
``kill -9``s every process in turn and times kill -> the supervisor's "is up again" (READY=1
from the new process) -> every servo following motion again (motion sees all servos alive,
none holding); then SIGSTOPs sim (it beats: WATCHDOG=1) and motion (judged by liveliness
unless it beats) and times the hang detection. Polling at 50 ms: figures are +-50 ms.
Run: ``python bench/bench_supervision.py [--rounds N]``.
"""
from __future__ import annotations

import argparse
import os
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO), str(REPO / "tests"), str(REPO / "tests" / "foundation")]

from helpers import Proc, free_port, stack_flags, wait_for  # noqa: E402
from test_failures import _all_hold, _latest_pid, _motion_state  # noqa: E402
from bench.report import write_json  # noqa: E402

PROCESSES = ("canbus", "sim", "sensing", "motion")


def _following(session, keys) -> bool:
    m = _motion_state(session, keys)
    return bool(m) and m["servos_alive"] == m["servos_total"] and not _all_hold(session, keys)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--watchdog-s", type=float, default=3.0, help="supervise.watchdog_s and liveliness_timeout_s")
    parser.add_argument("--out", default=str(REPO / "bench" / "results" / "supervision.json"))
    args = parser.parse_args()
    from common.config import load_config
    from common.keys import KeySpace
    from common.zenoh_session import open_session

    tmp = Path(tempfile.mkdtemp(prefix="hubot-bench-sup-"))
    zport = free_port()
    flags = stack_flags(zport, free_port(), tmp) + [
        "--set", f"supervise.watchdog_s={args.watchdog_s}", "--set", f"supervise.liveliness_timeout_s={args.watchdog_s}",
        "--set", "supervise.start_limit_burst=100", "--set", f'can.bridge_token_file="{tmp / "canbus.token"}"']
    up = Proc("hubot up", ["-m", "hubot.cli", "up", *flags, "--no-camera", "--diagnostic", "wave",
                           "--log-dir", str(tmp / "logs")])
    cfg = load_config(overrides=[f'zenoh.entry="tcp/127.0.0.1:{zport}"'], environ={})
    session, keys = open_session(cfg.zenoh), KeySpace(cfg.zenoh.prefix)
    up_again: dict[str, list[float]] = {p: [] for p in PROCESSES}
    following: dict[str, list[float]] = {p: [] for p in PROCESSES}
    hang: dict[str, list[float]] = {"sim": [], "motion": []}
    try:
        up.wait_line("all up", 120)
        wait_for(lambda: _following(session, keys), 60, "the servos to follow motion")
        for _ in range(args.rounds):
            for name in PROCESSES:
                pid = _latest_pid(up.output, name)
                t0 = time.monotonic()
                os.kill(pid, signal.SIGKILL)
                wait_for(lambda: _latest_pid(up.output, name) != pid, 60, f"{name} restarted")
                up.wait_line(f"{name} is up again (pid {_latest_pid(up.output, name)})", 60)
                up_again[name].append(time.monotonic() - t0)
                wait_for(lambda: _following(session, keys), 60, "the servos to follow again")
                following[name].append(time.monotonic() - t0)
            for name in hang:
                pid = _latest_pid(up.output, name)
                seen = up.output.count(f"{name} hung:")
                t0 = time.monotonic()
                os.kill(pid, signal.SIGSTOP)
                wait_for(lambda: up.output.count(f"{name} hung:") > seen, 60, f"{name} seen hung")
                hang[name].append(time.monotonic() - t0)
                wait_for(lambda: _following(session, keys), 60, "the servos to follow again")
        up.interrupt(60)
    finally:
        session.close()
        up.ensure_dead()

    def med(xs):
        return statistics.median(xs) if xs else float("nan")
    print(f"\n{'process':8s} {'kill -9 -> up again (s)':>24s} {'-> servos following (s)':>24s} {'SIGSTOP -> hung (s)':>20s}")
    for name in PROCESSES:
        h = f"{med(hang[name]):20.2f}" if name in hang else f"{'-':>20s}"
        print(f"{name:8s} {med(up_again[name]):24.2f} {med(following[name]):24.2f} {h}")
    print(f"(medians of {args.rounds} rounds; supervise.watchdog_s = liveliness_timeout_s = {args.watchdog_s} s, "
          f"restart_delay_s 0.5 s doubling)")
    write_json(args.out, {"rounds": args.rounds, "watchdog_s": args.watchdog_s, "kill9_up_again_s": up_again,
                          "kill9_following_s": following, "sigstop_hung_s": hang})
    return 0


if __name__ == "__main__":
    sys.exit(main())
