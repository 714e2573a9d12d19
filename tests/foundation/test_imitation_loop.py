"""The whole loop in real processes: the sim's person gestures, sensing tracks the glove,
motion learns each gesture (FSNN, SOM, SSGA-2), stores the trial and plays it on the arm."""
from __future__ import annotations

import json
import threading

import pytest

from common.can import protocol as proto
from common.joints import BY_NAME, NEUTRAL_POSE_RAD
from helpers import wait_for
from motion_cpu.learning.knowledge_base import KnowledgeBase
from stack import Stack

pytestmark = pytest.mark.slow


def test_gestures_become_stored_trials_and_arm_motions(tmp_path):
    # The person draws circle_cw twice, then circle_ccw twice (the sim's first two gestures).
    stack = Stack(tmp_path, motion_args=["--mode", "imitation"], camera=True,
                  extra=["--set", 'sim.gestures=["circle_cw", "circle_ccw"]'])
    events: list[dict] = []
    lock = threading.Lock()

    def on_event(sample):
        with lock:
            events.append(json.loads(sample.payload.to_bytes()))
    sub = stack.session.declare_subscriber(stack.keys.motion_events, on_event)

    def of(kind):
        with lock:
            return [e["detail"] for e in events if e["type"] == kind]
    try:
        wait_for(lambda: len(of("trial")) >= 2, 120, "two trials", step_s=0.2)
        wait_for(lambda: len(of("reproduced")) >= 1, 60, "a trial played on the arm", step_s=0.2)
        state = stack.state("motion")
    finally:
        sub.undeclare()
        codes = stack.close()
    assert all(c == 0 for c in codes.values()), codes
    first, second = of("trial")[:2]
    assert first["new"] and second["new"] and first["node"] != second["node"], (first, second)
    assert first["mean_error_mm"] < 10.0 and second["mean_error_mm"] < 10.0
    assert state["learning"]["trials"] >= 2 and state["learning"]["nodes_used"] >= 2
    # The arm really moved away from its neutral pose while reproducing.
    pitch = BY_NAME["r_shoulder_pitch"].node_id
    commanded = [f.position_rad for _, f in stack.monitor.decoded()
                 if isinstance(f, proto.JointCommandFrame) and f.node_id == pitch]
    assert max(abs(q - NEUTRAL_POSE_RAD["r_shoulder_pitch"]) for q in commanded) > 0.3
    # Every trial the process announced is in the knowledge base, one committed transaction each.
    with KnowledgeBase(tmp_path) as kb:
        trials = kb.trials()
        assert [t.id for t in trials][:2] == [first["trial"], second["trial"]]
        assert {t.node for t in trials[:2]} == {first["node"], second["node"]}
        assert kb.node(first["node"]) is not None and kb.array("som_weights") is not None
