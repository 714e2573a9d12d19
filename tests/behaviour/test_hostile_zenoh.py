"""Hostile input on every key the motion process subscribes: 10^4 malformed payloads per key crash
nothing, are all counted, move nothing, and leave memory flat (real processes: bridge, motion, sim).
Whether the command stream keeps its rate through a flood is timing: bench/bench_estop.py measures it."""
from __future__ import annotations

import random
import time

import pytest
import zenoh

from common.can import protocol as proto
from common.joints import ARM_JOINTS, BY_NAME
from foundation.stack import Stack
from helpers import wait_for

pytestmark = pytest.mark.slow
PER_KEY = 10_000
#: The flood's pace (payloads/s, all keys together), as a hostile local client managed in the probe.
RATE_PER_S = 10_000
ARM_NODES = {BY_NAME[n].node_id for arm in ARM_JOINTS.values() for n in arm}


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS")


def malformed(rng: random.Random, json_key: bool) -> bytes:
    """A payload every decoder must refuse: junk bytes, wrong words, broken or hostile JSON."""
    choices = [
        lambda: bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40))),
        lambda: b"dance" + str(rng.random()).encode(),
        lambda: b"[" * rng.randrange(1000, 5000),
        lambda: b'{"frame": ' + b"9" * rng.randrange(5000, 9000) + b"}",
        lambda: b'{"frame": 1, "stamp": NaN, "found": true, "u": 1, "v": 2}',
        lambda: b'{"frame": "x", "stamp": 1.0, "found": true}',
        lambda: b"x" * rng.randrange(70_000, 120_000),
    ]
    if json_key:
        choices.append(lambda: b'{"frame": 1e400, "stamp": 1, "found": false}')
    return rng.choice(choices)()


def flood(stack, keys: list[str], rng: random.Random) -> None:
    """PER_KEY malformed payloads on each key, interleaved, paced at RATE_PER_S."""
    pubs = [stack.session.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK) for k in keys]
    payloads = [(pub, malformed(rng, key in keys[2:])) for _ in range(PER_KEY) for pub, key in zip(pubs, keys)]
    start = time.monotonic()
    for i, (pub, payload) in enumerate(payloads):
        pub.put(payload)
        if i % 100 == 99:  # pace the flood: sleep off whatever is ahead of the schedule
            ahead = start + (i + 1) / RATE_PER_S - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
    for pub in pubs:
        pub.undeclare()


def test_ten_thousand_malformed_payloads_per_key(tmp_path):
    stack = Stack(tmp_path, motion_args=["--mode", "imitation"])
    try:
        pid = stack.procs["motion"].proc.pid
        wait_for(lambda: (m := stack.state("motion")) and all(j["position_rad"] is not None and not j["holding"]
                                                              for j in m["joints"].values()), 30,
                 "every servo commanded (out of its boot hold)")
        keys = [stack.keys.motion_mode, stack.keys.motion_estop, stack.keys.sensing_hand, stack.keys.sensing_human]
        total = PER_KEY * len(keys)
        rss = [rss_mb(pid)]
        t_flood = time.monotonic()
        for round_no in range(2):  # the second flood shows whether memory grows with the input
            before = stack.state("motion")["rejected_messages"]
            flood(stack, keys, random.Random(round_no))
            wait_for(lambda: stack.state("motion")["rejected_messages"] - before >= total, 180,
                     f"{total} rejected payloads counted", step_s=0.5)
            assert stack.state("motion")["rejected_messages"] - before == total
            rss.append(rss_mb(pid))
        state = stack.state("motion")
        assert state["mode"] == "imitation" and state["estop"] is False
        assert stack.procs["motion"].proc.poll() is None
        # Nothing moved: every arm command during the floods is the resting one.
        arm = [(t, f) for t, f in stack.monitor.decoded(t_flood) if isinstance(f, proto.JointCommandFrame)
               and f.node_id in ARM_NODES]
        assert arm and len({(f.node_id, round(f.position_rad, 4)) for _, f in arm}) == len(ARM_NODES)
        print(f"motion RSS {rss[0]:.1f} MB, after one flood {rss[1]:.1f} MB, after a second {rss[2]:.1f} MB")
        assert rss[2] - rss[1] < 8, rss  # flat: a second flood of the same size adds (almost) nothing
    finally:
        codes = stack.close()
    assert all(c == 0 for c in codes.values()), codes
