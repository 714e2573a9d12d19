"""Answer latency: from the hand sample at which the segmenter closes a known gesture to the first
JointCommand frame of the answer on the bus (p50, p99).

Real processes (CAN bridge, sim without camera, motion in interaction with a knowledge base
learned beforehand); the hand stream is published on hubot/sensing/hand as sensing would; a
monitor on the bridge sees the frames. The answer's first frame is the first arm command that
differs from the resting command by at least one DBC step (0.1 mrad): it includes the
trajectory generator's jerk-limited start. Run: ``python bench/bench_answer.py [--rounds N]``.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO), str(REPO / "tests"), str(REPO / "tests" / "foundation")]

from common.can import protocol as proto  # noqa: E402
from common.config import Config  # noqa: E402
from common.joints import ARM_JOINTS, BY_NAME  # noqa: E402
from evaluation.hand_stream import closing_index, publish, samples  # noqa: E402
from evaluation.known_gestures import seed_knowledge, shape  # noqa: E402
from helpers import wait_for  # noqa: E402
from stack import Stack  # noqa: E402
from bench.report import RESULTS_DIR, percentile, write_json  # noqa: E402

DURATION_S = 2.0
ARM_NODES = {BY_NAME[n].node_id for arm in ARM_JOINTS.values() for n in arm}
STEP_RAD = 1e-4


def moving_command(since_s: float):
    """A frame matcher, fed every frame in order: true on the first arm JointCommand after ``since_s``
    that differs from the one before it."""
    last: dict[int, float] = {}

    def match(t: float, f) -> bool:
        if not isinstance(f, proto.JointCommandFrame) or f.node_id not in ARM_NODES:
            return False
        moved = t >= since_s and f.node_id in last and abs(f.position_rad - last[f.node_id]) >= STEP_RAD - 1e-9
        last[f.node_id] = f.position_rad
        return moved
    return match


def arms_at_rest(stack, for_s: float = 0.5) -> bool:
    t0 = time.monotonic() - for_s
    match = moving_command(t0)
    return not any(match(t, f) for t, f in stack.monitor.decoded(t0 - 0.05))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--quick", action="store_true", help="5 rounds")
    args = ap.parse_args()
    rounds = 5 if args.quick else args.rounds
    cfg = Config()
    latencies: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        seed_knowledge(tmp, cfg, ("circle_cw",), DURATION_S)
        stack = Stack(Path(tmp), motion_args=["--mode", "interaction"],
                      extra=["--set", 'behaviour.answer_policy="same_phase"'])
        breakdown: list[dict] = []
        events = stack.session.declare_subscriber(stack.keys.motion_events, lambda sample: (
            lambda e: breakdown.append(e["detail"]["latency_ms"]) if e.get("type") == "answering" else None)(
            json.loads(sample.payload.to_bytes())))
        try:
            for k in range(rounds):
                wait_for(lambda: arms_at_rest(stack), 30, "the arms at rest", step_s=0.1)
                stream = samples(shape("circle_cw", 100 + k), DURATION_S)
                sent: dict[int, float] = {}
                publish(stack.session, stack.keys.sensing_hand, stream, on_sample=lambda i, t: sent.__setitem__(i, t))
                # The samples now carry the stamps they were sent with, as the motion's segmenter saw them: the
                # same segmenter on them names the sample that closed the gesture there.
                close_at = closing_index(stream, cfg.segmentation)
                t_close = sent[close_at]
                t_first = stack.monitor.wait_first(moving_command(t_close), t_close - 0.05, 30,
                                                   "the answer's first command")
                latencies.append((t_first - t_close) * 1000)
                print(f"round {k + 1}: {latencies[-1]:.1f} ms", flush=True)
        finally:
            events.undeclare()
            stack.close()
    result = {"rounds": rounds, "p50_ms": statistics.median(latencies), "p99_ms": percentile(latencies, 0.99),
              "max_ms": max(latencies), "min_ms": min(latencies),
              # Inside motion (its "answering" events): the gesture queued, recognised, its clips prepared.
              "motion_ms_p50": {part: statistics.median(b[part] for b in breakdown if b.get(part) is not None)
                                for part in ("queued", "recognise", "prepare")} if breakdown else None,
              "recognised_ahead": sum(bool(b.get("recognised_ahead")) for b in breakdown)}
    print(f"\nanswer latency over {rounds} gestures: p50 {result['p50_ms']:.1f} ms, p99 {result['p99_ms']:.1f} ms, "
          f"min {result['min_ms']:.1f} ms, max {result['max_ms']:.1f} ms")
    if result["motion_ms_p50"]:
        print("inside motion, p50: " + ", ".join(f"{k} {v:.2f} ms" for k, v in result["motion_ms_p50"].items())
              + f"; recognised while the hand rested: {result['recognised_ahead']} of {len(breakdown)}")
    write_json(RESULTS_DIR / "answer.json", result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
