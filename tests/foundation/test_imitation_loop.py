"""The whole loop in real processes: the sim's person gestures, sensing tracks the glove, motion
learns each gesture (FSNN, SOM, SSGA-2), stores the trial and plays it on the arm; a restarted
motion process in interaction mode recognises the gestures from the stored knowledge."""
from __future__ import annotations

import json
import threading
from collections import Counter

import pytest

from common.can import protocol as proto
from common.joints import BY_NAME, NEUTRAL_POSE_RAD
from helpers import Proc, wait_for
from motion_cpu.learning.knowledge_base import KnowledgeBase
from stack import Stack

pytestmark = pytest.mark.slow


class Recorder:
    """Motion events in order, and which gesture the sim's person showed at each camera frame."""

    def __init__(self, stack: Stack) -> None:
        self.events: list[dict] = []
        self.limit: int | None = None
        self.gesture_at: dict[int, str] = {}
        self.lock = threading.Lock()
        self.subs = [stack.session.declare_subscriber(stack.keys.motion_events, self._on_event),
                     stack.session.declare_subscriber(stack.keys.sim_truth, self._on_truth)]

    def _on_event(self, sample) -> None:
        with self.lock:
            self.events.append(json.loads(sample.payload.to_bytes()))

    def _on_truth(self, sample) -> None:
        truth = json.loads(sample.payload.to_bytes())
        if truth["frame"] >= 0 and truth.get("gesture"):
            with self.lock:
                self.gesture_at[truth["frame"]] = truth["gesture"]["name"]

    def freeze(self) -> None:
        """Judge only the events up to now (gestures still arriving while the stack stops are not the test's)."""
        with self.lock:
            self.limit = len(self.events)

    def _events(self) -> list[dict]:
        return self.events[:self.limit] if self.limit is not None else self.events

    def of(self, kind: str) -> list[dict]:
        with self.lock:
            return [e["detail"] for e in self._events() if e["type"] == kind]

    def answers(self, kind: str) -> list[tuple[str, dict]]:
        """(gesture the person showed, detail) for each ``kind`` event, paired with the gesture event before it."""
        out, shown = [], None
        with self.lock:
            for e in self._events():
                if e["type"] == "gesture":
                    first, last = e["detail"]["frames"]
                    shown = self._name((first, last))
                elif e["type"] == kind:
                    frames = e["detail"].get("frames")  # the gesture it is about (one may wait meanwhile)
                    out.append((self._name(frames) if frames else shown, e["detail"]))
        return out

    def _name(self, frames) -> str | None:
        """The gesture the person drew over most of these camera frames."""
        first, last = frames[:2]
        names = Counter(self.gesture_at.get(f) for f in range(first, last + 1)) - Counter({None: 10**9})
        return names.most_common(1)[0][0] if names else None

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()


def test_gestures_are_learned_stored_played_and_recognised_after_a_restart(tmp_path):
    stack = Stack(tmp_path, motion_args=["--mode", "imitation"], camera=True,
                  extra=["--set", 'sim.gestures=["circle_cw", "circle_ccw"]'])
    rec = Recorder(stack)
    try:
        wait_for(lambda: {name for name, _ in rec.answers("trial")} >= {"circle_cw", "circle_ccw"}, 120,
                 "a learning trial of each gesture", step_s=0.2)
        learned: dict[str, list[dict]] = {}  # gesture name -> its trials (one gesture may take two nodes)
        for name, detail in rec.answers("trial"):
            learned.setdefault(name, []).append(detail)
        # A motion process started afresh knows only what the knowledge base kept.
        assert stack.procs["motion"].interrupt() == 0
        stack.procs["motion"] = Proc("motion", ["-m", "motion_cpu.main", *stack.flags, "--mode", "interaction"])
        stack.procs["motion"].wait_line("hubot-motion: up", 30)
        wait_for(lambda: len(rec.of("answered")) >= 3, 120, "three gestures answered in interaction", step_s=0.2)
        rec.freeze()
        state = stack.state("motion")
    finally:
        rec.close()
        codes = stack.close()
    assert all(c == 0 for c in codes.values()), codes
    nodes = {name: {d["node"] for d in trials} for name, trials in learned.items()}
    assert learned["circle_cw"][0]["new"] and learned["circle_ccw"][0]["new"]
    assert not nodes["circle_cw"] & nodes["circle_ccw"], nodes  # the two directions never share a node
    assert all(d["mean_error_mm"] < 10.0 for trials in learned.values() for d in trials)
    recognised = rec.answers("recognised")
    unknown = rec.answers("unknown_gesture")
    # Recognition itself is not perfect (a circle drawn once is learnt from one trial): two of the
    # three answered, and a majority, on the node their gesture was learnt on shows the knowledge base
    # came back (a lost one would answer nothing). A gesture judged unknown is not counted: when the
    # first circle_cw of the session was learnt with the hand's raise into view, later ones lie 0.67+
    # from every node, above som.answer_threshold (docs/learning.md).
    right = [d["node"] in nodes.get(shown, set()) for shown, d in recognised]
    assert len(recognised) >= 3 and sum(right) >= 2 and sum(right) > len(right) / 2, \
        ([(n, d["node"], d["quantisation_error"]) for n, d in recognised],
         [(n, d["nearest_node"], d["quantisation_error"]) for n, d in unknown], nodes)
    assert state["mode"] == "interaction" and state["learning"]["trials"] == len(rec.of("trial"))
    # The arm really moved away from its neutral pose while reproducing and answering.
    pitch = BY_NAME["r_shoulder_pitch"].node_id
    commanded = [f.position_rad for _, f in stack.monitor.decoded()
                 if isinstance(f, proto.JointCommandFrame) and f.node_id == pitch]
    assert max(abs(q - NEUTRAL_POSE_RAD["r_shoulder_pitch"]) for q in commanded) > 0.3
    # Every trial the process announced is in the knowledge base, one committed transaction each.
    # An answered gesture is refined in the background, so the knowledge base may hold trials committed
    # after the recorder froze: what was announced is its first trials, in order.
    with KnowledgeBase(tmp_path) as kb:
        committed = [t.id for t in kb.trials()]
        announced = [d["trial"] for d in rec.of("trial")]
        assert committed[:len(announced)] == announced and len(committed) == len(set(committed)), \
            (committed, announced)
        assert all(kb.node(n) is not None for ns in nodes.values() for n in ns)
