"""Imitative learning (paper section 2.2, Fig. 3): each gesture is a trial - FSNN + SOM name a node,
SSGA-2 plans the arm trajectory from that node's best (eq. 6), the knowledge base commits it, and
the arm reproduces it, timed like the person's.

Entered from interaction with a novel gesture, it learns that gesture at once and then
suggests interaction again; pinned by the operator, it learns every gesture it sees.
"""
from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from common.config.behaviour import BehaviourConfig
from common.joints import ARM_JOINTS
from common.messages import HandSample, HumanObservation
from common.modes import BehaviourName
from motion_cpu.actuation.arbiter import Channel
from motion_cpu.actuation.player import Clip
from motion_cpu.behaviour.base import BehaviourContext, Suggestion
from motion_cpu.behaviour.gestures import GestureWorker
from motion_cpu.behaviour.head_servo import HeadServo
from motion_cpu.behaviour.segmentation import Gesture
from motion_cpu.behaviour.presence import Presence
from motion_cpu.behaviour.steady_head import SteadyHead

OWNER = BehaviourName.IMITATION.value


class ImitationBehaviour:
    """Learns from each gesture and plays what it learned on the imitation arm."""

    name = BehaviourName.IMITATION

    def __init__(self, ctx: BehaviourContext, worker: GestureWorker, head: HeadServo, arm: str,
                 cfg: BehaviourConfig) -> None:
        self.ctx, self.worker, self.head, self.arm, self.cfg = ctx, worker, head, arm, cfg
        self._lock = threading.Lock()
        self._pending: Suggestion | None = None
        self._head = SteadyHead(head.request, lambda: worker.segmenter.active or worker.busy)
        self.presence = Presence(worker.learner.image_size)
        self.last_trial: dict[str, Any] | None = None
        self.reproduced = 0

    def enter(self, now_s: float, payload: Any = None) -> None:
        with self._lock:
            self._pending = None
        self.presence.reset(now_s)
        self.ctx.arbiter.claim(OWNER, Channel.HEAD, self._head)
        if isinstance(payload, Gesture):  # the novel gesture interaction handed over
            self.worker.submit(payload, "trial", self._trial)

    def exit(self, now_s: float) -> None:
        self.worker.cancel()
        self.ctx.arbiter.release(OWNER)

    def on_hand(self, sample: HandSample) -> None:
        self.presence.hand(sample, self.ctx.clock())
        self.worker.feed(sample, "trial", self._trial)

    def on_human(self, obs: HumanObservation) -> None:
        now = self.ctx.clock()
        self.head.update(obs, now)
        self.presence.human(obs, now)

    def tick(self, now_s: float) -> Suggestion | None:
        self.worker.player.tick(now_s)
        with self._lock:
            pending, self._pending = self._pending, None
        if pending is not None:
            return pending
        lost_s = self.presence.lost_for_s(now_s)
        if not self.worker.busy and lost_s > self.cfg.person_lost_s:
            return Suggestion(BehaviourName.SEARCH, f"person out of view for {lost_s:.1f} s")
        return None

    def _trial(self, gesture: Gesture, alive) -> None:
        """The worker's job: learn from the gesture (committed), then reproduce it."""
        current = self.ctx.measured()
        start = [current.get(n) for n in ARM_JOINTS[self.arm]]
        t0 = time.monotonic()
        result = self.worker.learner.trial(gesture, self.arm, None if None in start else np.array(start))
        plan_ms = (time.monotonic() - t0) * 1000
        plan = result.plan
        self.last_trial = {"trial": result.trial_id, "node": result.node, "new": result.is_new,
                           "quantisation_error": round(result.quantisation_error, 4),
                           "fitness": round(plan.fitness, 5), "mean_error_mm": round(plan.mean_error_m * 1000, 2),
                           "evaluations": plan.evaluations, "plan_ms": round(plan_ms, 1),
                           "configurations": int(len(plan.trajectory_rad))}
        self.ctx.emit("trial", **self.last_trial)
        if alive():
            clip = Clip.of(result.arm, plan.trajectory_rad, getattr(plan, "times_s", None), gesture.duration_s)
            end_s = self.worker.player.play(OWNER, [(clip, 0.0)], self.ctx.clock())
            if self.worker.wait_played(end_s, alive):
                self.reproduced += 1
                self.ctx.emit("reproduced", trial=result.trial_id, node=result.node,
                               duration_s=round(clip.duration_s * self.worker.player.last_slowdown, 3),
                               slowdown=round(self.worker.player.last_slowdown, 3))
        with self._lock:
            self._pending = Suggestion(BehaviourName.INTERACTION,
                                       f"trial {result.trial_id} learned node {result.node}")

    def summary(self) -> dict[str, Any]:
        learner = self.worker.learner
        return {"trials": learner.trials, "nodes_used": int(np.count_nonzero(learner.som.hits)),
                "gestures": self.worker.segmenter.stats.emitted, "reproduced": self.reproduced,
                "skipped": self.worker.skipped, "wrong_size": self.worker.wrong_size, "last_trial": self.last_trial}
