"""An operator switches modes by hand with zenoh-cli: each pinned mode holds, ``auto`` hands control
back to perception, and unknown words change nothing (real processes: bridge, motion, sim)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading

import pytest

from foundation.stack import Stack
from helpers import wait_for

pytestmark = pytest.mark.slow
ZENOH_CLI = shutil.which("zenoh", path=os.path.dirname(sys.executable)) or shutil.which("zenoh") or "zenoh"
PERSON_LOST_S = 1.0


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    s = Stack(tmp_path_factory.mktemp("modes"), extra=["--set", f"behaviour.person_lost_s={PERSON_LOST_S}",
                                                       "--set", "motion.state_period_s=0.1"])
    yield s
    codes = s.close()
    assert codes == {"sim": 0, "motion": 0, "canbus": 0}, codes


def put(stack, key: str, value: str) -> None:
    out = subprocess.run([ZENOH_CLI, "--mode", "peer", "--cfg", "scouting/multicast/enabled:false",
                          "--connect", f"tcp/127.0.0.1:{stack.zenoh_port}", "put", "-k", key, "-v", value],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


class StateLog:
    """Every published motion state, to check what held over a stretch of time."""

    def __init__(self, stack) -> None:
        self.states: list[dict] = []
        self._lock = threading.Lock()
        self.sub = stack.session.declare_subscriber(stack.keys.motion_state, self._on)

    def _on(self, sample) -> None:
        with self._lock:
            self.states.append(json.loads(sample.payload.to_bytes()))

    def since(self, n: int) -> list[dict]:
        with self._lock:
            return self.states[n:]

    def __len__(self) -> int:
        with self._lock:
            return len(self.states)


def test_each_pinned_mode_holds_and_auto_hands_control_back(stack):
    log = StateLog(stack)
    try:
        for mode in ("interaction", "imitation", "search"):
            put(stack, stack.keys.motion_mode, mode)
            wait_for(lambda: (s := log.since(0)) and s[-1]["mode"] == mode and s[-1]["behaviour"] == mode, 30,
                     f"behaviour {mode}")
            start = len(log)
            # No person is in view: under auto this would fall back to search within PERSON_LOST_S.
            wait_for(lambda: len(log.since(start)) >= int(3 * PERSON_LOST_S / 0.1), 30, "3 x the lost timeout of states")
            assert {s["behaviour"] for s in log.since(start)} == {mode}
        put(stack, stack.keys.motion_mode, "interaction")
        wait_for(lambda: log.since(0)[-1]["behaviour"] == "interaction", 30, "interaction")
        put(stack, stack.keys.motion_mode, "auto")
        state = wait_for(lambda: (s := log.since(0)[-1]) and s["mode"] == "auto" and s, 30, "mode auto")
        assert state["behaviour"] == "search"  # auto starts its policy over: nobody is in view
        assert state["coordination"]["reason"]
    finally:
        log.sub.undeclare()


def test_unknown_words_change_nothing(stack):
    put(stack, stack.keys.motion_mode, "imitation")
    wait_for(lambda: stack.state("motion")["behaviour"] == "imitation", 30, "imitation")
    before = stack.state("motion")["rejected_messages"]
    for word in ("dance", "AUTO!", " ", "search search", '{"mode": "search"}'):
        put(stack, stack.keys.motion_mode, word)
    wait_for(lambda: stack.state("motion")["rejected_messages"] - before >= 5, 30, "5 rejected words counted")
    state = stack.state("motion")
    assert state["mode"] == "imitation" and state["behaviour"] == "imitation"
