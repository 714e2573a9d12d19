"""Real processes: hubot-sim -> Zenoh frames -> hubot-sensing -> hand messages, checked against the sim's truth."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from common.config import load_config
from common.keys import KeySpace
from common.messages import HandObservation, SensingState, SimTruth
from common.zenoh_session import Inbox, get_one, open_session


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(module: str, *args: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", module, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)


def stop(proc: subprocess.Popen) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return proc.returncode, out


def test_sim_to_sensing_hand_messages_match_truth():
    entry = f"tcp/127.0.0.1:{free_port()}"
    cfg = load_config(overrides=[f'zenoh.entry="{entry}"', 'zenoh.prefix="test3"'])
    keys = KeySpace(cfg.zenoh.prefix)
    truths: dict[int, dict] = {}
    hands: dict[int, HandObservation] = {}
    lock, enough = threading.Lock(), threading.Event()

    def on_truth(t: SimTruth) -> None:
        if t.frame >= 0 and t.glove is not None:
            with lock:
                truths[t.frame] = t.glove

    def on_hand(h: HandObservation) -> None:
        with lock:
            hands[h.frame] = h
            paired = [f for f, hh in hands.items() if hh.found and truths.get(f, {}).get("visible")]
            if len(paired) >= 90:
                enough.set()

    session = open_session(cfg.zenoh, role="listen")
    inbox = Inbox()
    subs = [inbox.subscribe(session, keys.sim_truth, SimTruth.decode, on_truth),
            inbox.subscribe(session, keys.sensing_hand, HandObservation.decode, on_hand)]
    common = ["--connect", entry, "--prefix", "test3"]
    sim = start("sim.main", *common, "--can-interface", "virtual", "--can-channel", "test3")
    sensing = start("sensing_cpu.main", *common, "--camera", "sim")
    try:
        assert enough.wait(120), f"only {len(hands)} hand messages, {len(truths)} truths"
        state = SensingState.decode(get_one(session, keys.sensing_state, timeout_s=5.0))
        assert state.camera == "sim" and state.camera_ok and state.frames > 90
        assert set(state.stage_ms) >= {"human", "hand", "total"}
    finally:
        codes = [stop(sensing), stop(sim)]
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
