"""Hostile input on every key the motion process subscribes: 10^4 malformed payloads per key crash
nothing, move nothing, and leave memory flat (real processes: bridge, motion, sim). Every payload on the
operator keys is rejected and counted; on the sensing streams Zenoh takes at most
``zenoh.sensing_ingress_max_hz`` a second from the flooder and drops the rest before Python, and what it
takes is counted. Whether the command stream and the e-stop keep their time through a flood is timing:
bench/bench_estop.py measures it."""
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


def settled(count, at_least: int, timeout_s: float) -> int:
    """``count()`` once it reached ``at_least`` and then did not change for a second (within ``timeout_s``)."""
    last = {"value": None, "since": time.monotonic()}

    def steady() -> int | None:
        value, now = count(), time.monotonic()
        if value != last["value"]:
            last.update(value=value, since=now)
            return None
        return value if value >= at_least and now - last["since"] >= 1.0 else None
    return wait_for(steady, timeout_s, f"at least {at_least} rejected payloads counted, then no more", step_s=0.25)


def test_ten_thousand_malformed_payloads_per_key(tmp_path):
    stack = Stack(tmp_path, motion_args=["--mode", "imitation"])
    try:
        pid = stack.procs["motion"].proc.pid
        wait_for(lambda: (m := stack.state("motion")) and all(j["position_rad"] is not None and not j["holding"]
                                                              for j in m["joints"].values()), 30,
                 "every servo commanded (out of its boot hold)")
        keys = [stack.keys.motion_mode, stack.keys.motion_estop, stack.keys.sensing_hand, stack.keys.sensing_human]
        operator_total = 2 * PER_KEY  # the e-stop and mode keys are never rate-limited: all counted
        stream_hz = stack.cfg.zenoh.sensing_ingress_max_hz
        rss = [rss_mb(pid)]
        t_flood = time.monotonic()
        for round_no in range(2):  # the second flood shows whether memory grows with the input
            before = stack.state("motion")["rejected_messages"]
            t0 = time.monotonic()
            flood(stack, keys, random.Random(round_no))
            flood_s = time.monotonic() - t0
            counted = settled(lambda: stack.state("motion")["rejected_messages"] - before, operator_total, 180)
            # The two sensing keys let through at most their rate limit over the flood (and a little slack for
            # the limiter's first sample and the flood's ramp), far fewer than the 2 x 10^4 sent.
            streams = counted - operator_total
            assert 0 < streams <= 2 * (stream_hz * flood_s * 1.25 + 10), (counted, flood_s)
            assert streams < PER_KEY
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
