"""Interaction with the person (paper section 4): recognise each gesture; answer a known one with its
node's learned motion on both arms (``reproduction.py``); a novel one is offered to imitation.

Recognition starts as soon as the hand comes to rest (the worker's look-ahead); when the
segmenter then ends that very gesture, its answer starts without recognising it again.

The head keeps the person centred while it runs. Under ``auto`` the coordinator follows the
suggestions: a novel gesture -> an imitation trial on that very gesture; the person lost -> search.
"""
from __future__ import annotations

import time
from typing import Any

import numpy as np

from common.config.behaviour import BehaviourConfig
from common.modes import BehaviourName
from motion_cpu.actuation.player import Clip
from motion_cpu.behaviour.base import BehaviourContext, Suggestion
from motion_cpu.behaviour.facing import FacingBehaviour
from motion_cpu.behaviour.gestures import GestureWorker
from motion_cpu.behaviour.head_servo import HeadServo
from motion_cpu.behaviour.reproduction import ReproductionPolicy
from motion_cpu.behaviour.segmentation import Gesture


def at_tempo(times_s: np.ndarray | None, duration_s: float, tempo_range: float) -> np.ndarray | None:
    """A learned motion's times stretched to a gesture of ``duration_s``, within 1/range .. range of the learned tempo."""
    if times_s is None or len(times_s) < 2 or times_s[-1] <= 0.0 or duration_s <= 0.0:
        return times_s
    stretch = float(np.clip(duration_s / times_s[-1], 1.0 / tempo_range, tempo_range))
    return np.asarray(times_s, dtype=float) * stretch


class InteractionBehaviour(FacingBehaviour):
    """Recognises gestures and answers known ones; suggests imitation for a novel one."""

    name = BehaviourName.INTERACTION
    what = "answer"

    def __init__(self, ctx: BehaviourContext, worker: GestureWorker, head: HeadServo,
                 policy: ReproductionPolicy, cfg: BehaviourConfig) -> None:
        super().__init__(ctx, worker, head, cfg)
        self.policy = policy
        self.answered = 0
        self.unknown = 0
        self.last_answer: dict[str, Any] | None = None
        self._ahead: tuple[Gesture, Any, Any] | None = None  # (gesture, match, motion) recognised ahead
        self.recognised_ahead = 0

    def enter(self, now_s: float, payload: Any = None) -> None:
        self._ahead = None  # knowledge may have grown since
        super().enter(now_s, payload)

    def job(self):
        return self._answer

    def ahead(self):
        return self._recognise_ahead

    def _recognise_ahead(self, gesture: Gesture) -> None:
        """The worker's look-ahead: recognise the gesture the segmenter expects to end."""
        self._ahead = (gesture, *self.worker.learner.answer(gesture))

    def _recognise(self, gesture: Gesture):
        """The SOM's match, the node's motion, and whether the look-ahead had them (it saw this very gesture)."""
        ahead, self._ahead = self._ahead, None
        if ahead is not None and _same(ahead[0], gesture):
            self.recognised_ahead += 1
            return ahead[1], ahead[2], True
        return (*self.worker.learner.answer(gesture), False)

    def _answer(self, gesture: Gesture, alive) -> None:
        """The worker's job: recognise, then answer with both arms or offer the gesture to imitation."""
        t0 = time.perf_counter()
        match, motion, ahead = self._recognise(gesture)
        t1 = time.perf_counter()
        qe = round(match.quantisation_error, 4)
        if motion is None:
            self.unknown += 1
            self.ctx.emit("unknown_gesture", nearest_node=match.node, quantisation_error=qe)
            self.suggest(Suggestion(BehaviourName.IMITATION,
                                    f"novel gesture (nearest node {match.node}, quantisation error {qe})",
                                    payload=gesture))
            return
        times_s = at_tempo(getattr(motion, "times_s", None), gesture.duration_s, self.cfg.answer_tempo_range)
        clip = Clip.of(motion.arm, motion.trajectory_rad, times_s, gesture.duration_s)
        answer, clips = self.policy.clips(self.policy.choose(match.node), match.node, clip)
        self.ctx.emit("recognised", node=match.node, quantisation_error=qe, arm=motion.arm, answer=answer)
        if not alive():
            return
        end_s = self.worker.player.play(self.owner, clips, self.ctx.clock())
        t2 = time.perf_counter()
        self.last_answer = {"node": match.node, "answer": answer,
                            "arms": [c.arm for c, _ in clips], "delays_s": [round(d * self.worker.player.last_slowdown, 3) for _, d in clips],
                            "duration_s": round(clip.duration_s * self.worker.player.last_slowdown, 3),
                            "slowdown": round(self.worker.player.last_slowdown, 3),
                            "approach_s": round(self.worker.player.last_approach_s, 3),
                            # Where the time to the first command went: queue to worker, recognition (none
                            # left if the look-ahead recognised the gesture while the hand rested), clips.
                            "latency_ms": {"queued": None if self.worker.last_wait_ms is None
                                           else round(self.worker.last_wait_ms, 2),
                                           "recognise": round((t1 - t0) * 1e3, 2), "recognised_ahead": ahead,
                                           "prepare": round((t2 - t1) * 1e3, 2)}}
        self.ctx.emit("answering", **self.last_answer)
        if self.worker.wait_played(end_s, alive):
            self.answered += 1
            self.ctx.emit("answered", node=match.node, answer=answer)

    def summary(self) -> dict[str, Any]:
        return {"answered": self.answered, "unknown": self.unknown, "recognised_ahead": self.recognised_ahead,
                "last_answer": self.last_answer,
                "head": self.head.summary() if hasattr(self.head, "summary") else {}}


def _same(a: Gesture, b: Gesture) -> bool:
    """The same samples (path and times) and frames."""
    return (a.first_frame == b.first_frame and a.last_frame == b.last_frame
            and np.array_equal(a.timestamps_s, b.timestamps_s) and np.array_equal(a.path_uv, b.path_uv))
