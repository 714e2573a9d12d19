"""Real processes: hubot-sim -> Zenoh frames -> hubot-sensing -> hand messages, checked against the sim's truth."""
from __future__ import annotations

import threading
import time

import numpy as np

from common.config import load_config
from common.keys import KeySpace
from common.messages import CameraFrame, HandSample, SensingState, SimTruth
from common.zenoh_session import Inbox, get_one, open_session
from helpers import Proc, free_port, wait_for


def test_sim_to_sensing_hand_messages_match_truth():
    entry = f"tcp/127.0.0.1:{free_port()}"
    cfg = load_config(overrides=[f'zenoh.entry="{entry}"', 'zenoh.prefix="test3"'])
    keys = KeySpace(cfg.zenoh.prefix)
    truths: dict[int, dict] = {}
    hands: dict[int, HandSample] = {}
    lock, enough = threading.Lock(), threading.Event()

    def on_truth(t: SimTruth) -> None:
        if t.frame >= 0 and t.glove is not None:
            with lock:
                truths[t.frame] = t.glove

    def on_hand(h: HandSample) -> None:
        with lock:
            hands[h.frame] = h
            paired = [f for f, hh in hands.items() if hh.found and truths.get(f, {}).get("visible")]
            if len(paired) >= 90:
                enough.set()

    session = open_session(cfg.zenoh, role="listen")
    inbox = Inbox()
    subs = [inbox.subscribe(session, keys.sim_truth, SimTruth.decode, on_truth),
            inbox.subscribe(session, keys.sensing_hand, HandSample.decode, on_hand)]
    common = ["--connect", entry, "--prefix", "test3"]
    sim = Proc("sim", ["-m", "sim.main", *common, "--can-interface", "virtual", "--can-channel", "test3"])
    sensing = Proc("sensing", ["-m", "sensing_cpu.main", *common, "--camera", "sim"])
    try:
        assert enough.wait(120), f"only {len(hands)} hand messages, {len(truths)} truths"
        state = SensingState.decode(get_one(session, keys.sensing_state, timeout_s=5.0))
        assert state.camera == "sim" and state.camera_ok and state.frames > 90
        assert set(state.stage_ms) >= {"human", "hand", "total"}
    finally:
        codes = [(sensing.interrupt(), sensing.output), (sim.interrupt(), sim.output)]
        for s in subs:
            s.undeclare()
        session.close()
    for code, out in codes:
        assert code == 0, out[-2000:]
    with lock:
        visible = [f for f in hands if truths.get(f, {}).get("visible")]
        hidden = [f for f in hands if f in truths and not truths[f]["visible"]]
        errors = [np.hypot(hands[f].u - truths[f]["u"], hands[f].v - truths[f]["v"]) for f in visible if hands[f].found]
    assert len(visible) >= 90 and len(hidden) > 10
    assert np.median(errors) <= 1.5 and np.percentile(errors, 95) <= 3.0
    assert len(errors) / len(visible) >= 0.95
    assert sum(hands[f].found for f in hidden) / len(hidden) <= 0.05


def test_a_camera_that_stops_is_reported_and_bad_frames_are_counted():
    """Frames from a test publisher; then silence, garbage, and frames again: the process keeps running."""
    entry = f"tcp/127.0.0.1:{free_port()}"
    cfg = load_config(overrides=[f'zenoh.entry="{entry}"', 'zenoh.prefix="test3b"'])
    keys = KeySpace(cfg.zenoh.prefix)
    session = open_session(cfg.zenoh, role="listen")
    sensing = Proc("sensing", ["-m", "sensing_cpu.main", "--connect", entry, "--prefix", "test3b", "--camera", "sim"])
    pub = session.declare_publisher(keys.sim_camera)
    image = np.full((120, 160, 3), 180, np.uint8)
    n = [0]

    def send(count: int) -> None:
        for _ in range(count):
            pub.put(CameraFrame(n[0], time.time(), image).encode())
            n[0] += 1
            time.sleep(1 / 30)

    def state() -> SensingState | None:
        payload = get_one(session, keys.sensing_state, timeout_s=2.0)
        return None if payload is None else SensingState.decode(payload)
    try:
        sensing.wait_line("hubot-sensing: up", 60)
        wait_for(lambda: (send(5), (s := state()) and s.frames > 0 and s.camera_ok)[1], 60, "frames processed")
        wait_for(lambda: (s := state()) and not s.camera_ok, 30, "camera_ok=false after the frames stop")
        for payload in (b"", b"HBCF" + bytes(30), b"not a frame at all"):
            pub.put(payload)
        wait_for(lambda: (s := state()) and s.rejected_messages >= 3, 30, "3 malformed frames counted")
        before = state().frames
        wait_for(lambda: (send(5), (s := state()) and s.camera_ok and s.frames > before)[1], 60, "camera back")
    finally:
        code = sensing.interrupt()
        pub.undeclare()
        session.close()
    assert code == 0, sensing.output
