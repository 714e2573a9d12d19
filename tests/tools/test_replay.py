"""Record -> replay equivalence: the recorded camera, replayed into a live sensing and motion process
(with only a servo bank for the arms, no simulated world), gives the same gesture -> node mapping."""
from __future__ import annotations

import collections
import json
import subprocess
import sys
import threading

import pytest

from common.config import load_config
from common.keys import KeySpace
from common.zenoh_session import open_session
from demo_runs import GESTURES
from helpers import REPO, Proc, free_port, stack_flags, wait_for
from hubot import mcap_io
from hubot.demo import seed_overrides

pytestmark = pytest.mark.slow


def _names_by_frame(recording) -> dict[int, str]:
    """The sim's truth in the recording: which gesture the person drew at each camera frame."""
    out = {}
    for m in mcap_io.read(recording):
        if m.topic.endswith("/sim/truth"):
            t = m.json()
            if t.get("frame", -1) >= 0 and t.get("gesture"):
                out[t["frame"]] = t["gesture"]["name"]
    return out


def _mapping(events: list[dict], names: dict[int, str]) -> list[tuple[str, int]]:
    """(gesture name, node) per imitation trial, the gesture named by the trial's frames (or the gesture event's before it)."""
    out, shown = [], None
    for e in events:
        if e["type"] == "gesture":
            first, last = e["detail"]["frames"]
            c = collections.Counter(names[f] for f in range(first, last + 1) if f in names)
            shown = c.most_common(1)[0][0] if c else None
        elif e["type"] == "trial" and e["detail"].get("source") != "refine":  # not interaction's refinements
            # A trial names its gesture's frames: a gesture cut while a trial ran waits and is the next trial.
            first, last = e["detail"].get("frames") or (None, None)
            if first is not None:
                c = collections.Counter(names[f] for f in range(first, last + 1) if f in names)
                out.append((c.most_common(1)[0][0] if c else None, e["detail"]["node"]))
            else:
                out.append((shown, e["detail"]["node"]))
    return out


def test_a_replayed_session_gives_the_same_recognition(first_demo, tmp_path):
    names = _names_by_frame(first_demo.recording)
    live = [(m.topic, m.json()) for m in mcap_io.read(first_demo.recording) if m.topic.endswith("/motion/events")]
    live_map = _mapping([e for _, e in live], names)
    assert {g for g, _ in live_map} == set(GESTURES)
    zport, bport = free_port(), free_port()
    flags = stack_flags(zport, bport, tmp_path / "data") + [x for o in seed_overrides(3) for x in ("--set", o)]
    cfg = load_config(overrides=[f'zenoh.entry="tcp/127.0.0.1:{zport}"'], environ={})
    keys = KeySpace(cfg.zenoh.prefix)
    procs: list[Proc] = []
    session = open_session(cfg.zenoh)
    events: list[dict] = []
    lock = threading.Lock()

    def on_event(sample):
        with lock:
            events.append(json.loads(sample.payload.to_bytes()))
    sub = session.declare_subscriber(keys.motion_events, on_event)
    try:
        procs.append(Proc("canbus", ["-m", "common.can.bridge", *flags]))
        procs[-1].wait_line("serving", 30)
        # The head's pose comes from the recording with the frames (the live head is not the camera's).
        procs.append(Proc("motion", ["-m", "motion_cpu.main", *flags, "--mode", "imitation",
                                     "--set", "motion.head_pose_rate_hz=0"]))
        procs[-1].wait_line("hubot-motion: up", 30)
        # Only the servo bank: no camera, no person; the camera frames come from the recording.
        procs.append(Proc("sim", ["-m", "sim.main", *flags, "--no-camera", "--set", "sim.person_enabled=false"]))
        procs[-1].wait_line("hubot-sim: up", 60)
        procs.append(Proc("sensing", ["-m", "sensing_cpu.main", *flags]))
        procs[-1].wait_line("hubot-sensing: up", 60)
        replay = subprocess.run([sys.executable, "-m", "hubot.cli", "replay", str(first_demo.recording),
                                 "--keys", "sim/camera", "motion/head", "--connect", f"tcp/127.0.0.1:{zport}"],
                                capture_output=True, text=True, timeout=180, cwd=REPO, stdin=subprocess.DEVNULL)
        assert replay.returncode == 0, replay.stderr
        try:
            wait_for(lambda: sum(e["type"] == "trial" for e in list(events)) >= len(live_map), 60,
                     "as many trials as the live session had")
        except AssertionError as err:
            with lock:
                got = _mapping(list(events), names)
            raise AssertionError(f"{err}: live {live_map}, replayed {got}") from None
        with lock:
            replayed_map = _mapping(list(events), names)
    finally:
        sub.undeclare()
        session.close()
        for p in reversed(procs):
            p.interrupt()
    # Each gesture is learned on the same node. Which repetitions became trials may differ: one drawn
    # while a trial runs waits, and a newer one replaces it, as the replay's pace decides.
    def first_node(mapping):
        out = {}
        for name, node in mapping:
            out.setdefault(name, node)
        return out
    assert first_node(replayed_map) == first_node(live_map), (live_map, replayed_map)
