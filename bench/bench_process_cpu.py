"""CPU share of each process in the demo's story: the sensing, motion, sim and CAN bridge processes.

Runs ``hubot demo`` (``--quick`` unless told otherwise) as a user would and samples each child's
CPU time (``/proc/PID/stat``: user + system) once a second; a process's share is its CPU time over
the wall time between its first and last sample, in % of one core. A second share leaves out each
process's first ``STARTUP_S`` seconds (its imports and set-up: motion's take ~1.3 s of CPU, a
tenth of a quick demo's), which is what a long story costs per second. The demo's own report
building is left out (it runs after the children have stopped).

Run ``python bench/bench_process_cpu.py [--mode auto] [--duration-s 90] [-- --set KEY=VALUE ...]``.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
from bench.report import write_json  # noqa: E402

RESULTS = REPO / "bench" / "results" / "process_cpu.json"
#: The module each child runs (common/cli/supervisor.py) -> the name it is reported by.
CHILDREN = {"sensing_cpu.main": "sensing", "motion_cpu.main": "motion", "sim.main": "sim",
            "common.can.bridge": "canbus"}
TICKS = os.sysconf("SC_CLK_TCK")
#: The steady share starts this long after a process's first sample (its start-up is over).
STARTUP_S = 10.0


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (children's children included), from /proc."""
    parents: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        parents.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        for child in parents.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def _sample(pid: int) -> tuple[str, float] | None:
    """(child name, CPU seconds) of a process that runs one of ``CHILDREN``, else None."""
    try:
        argv = (Path("/proc") / str(pid) / "cmdline").read_bytes().split(b"\0")
        fields = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    for module, name in CHILDREN.items():
        if module.encode() in argv:
            return name, (int(fields[11]) + int(fields[12])) / TICKS
    return None


def measure(demo_args: list[str]) -> dict[str, dict[str, float]]:
    """Run the demo; per child: CPU seconds, wall seconds sampled, and the share of one core (%)."""
    first: dict[str, tuple[float, float]] = {}
    steady: dict[str, tuple[float, float]] = {}
    last: dict[str, tuple[float, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "hubot.cli", "demo", "--plain", "--out", str(Path(tmp) / "report"), *demo_args]
        proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        try:
            while proc.poll() is None:
                now = time.monotonic()
                for pid in _descendants(proc.pid):
                    got = _sample(pid)
                    if got is not None:
                        first.setdefault(got[0], (now, got[1]))
                        if now - first[got[0]][0] >= STARTUP_S:
                            steady.setdefault(got[0], (now, got[1]))
                        last[got[0]] = (now, got[1])
                time.sleep(1.0)  # a sampling period, not a wait for an event
        finally:
            if proc.poll() is None:
                proc.terminate()
                proc.wait(timeout=60)
    out = {}
    for name, (t1, c1) in sorted(last.items()):
        t0, c0 = first[name]
        wall = t1 - t0
        ts, cs = steady.get(name, (t1, c1))
        out[name] = {"cpu_s": c1 - c0, "wall_s": wall, "percent_of_core": 100.0 * (c1 - c0) / wall if wall else 0.0,
                     "percent_of_core_after_startup": 100.0 * (c1 - cs) / (t1 - ts) if t1 > ts else float("nan")}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", default="auto", help="the demo's motion mode (default auto)")
    parser.add_argument("--full", action="store_true", help="the full story (default: --quick)")
    parser.add_argument("--quick", action="store_true", help="accepted for run-bench; the default")
    parser.add_argument("demo", nargs="*", help="more arguments for hubot demo (after --)")
    args = parser.parse_args(argv)
    demo_args = ["--mode", args.mode, *([] if args.full else ["--quick"]), *args.demo]
    shares = measure(demo_args)
    print(f"CPU per process in `hubot demo {' '.join(demo_args)}` (% of one core, sampled each second)")
    print(f"{'process':>8} | {'CPU s':>7} {'wall s':>7} {'% core':>7} | {f'% core after {STARTUP_S:.0f} s':>17}")
    for name, r in shares.items():
        print(f"{name:>8} | {r['cpu_s']:7.1f} {r['wall_s']:7.1f} {r['percent_of_core']:7.1f} | "
              f"{r['percent_of_core_after_startup']:17.1f}")
    write_json(RESULTS, {"demo_args": demo_args, "processes": shares})
    return 0


if __name__ == "__main__":
    sys.exit(main())
