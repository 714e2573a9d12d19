"""Imitative learning (paper section 2.2, Fig. 3): each gesture is a trial - FSNN + SOM name a node,
SSGA-2 plans the arm trajectory from that node's best (eq. 6), the knowledge base commits it, and
the arm reproduces it, timed like the person's.

Entered from interaction with a novel gesture, it learns that gesture at once and then
suggests interaction again; pinned by the operator, it learns every gesture it sees. A gesture
the person draws while a trial runs is the next trial: the hand-back waits until no gesture
does, so under ``auto`` it is learned and reproduced before interaction resumes. A trial that is
learned but not (fully) reproduced, because the behaviour ended first, says so (``gesture_skipped``).
"""
from __future__ import annotations

import time
from typing import Any

import numpy as np

from common.config.behaviour import BehaviourConfig
from common.joints import ARM_JOINTS
from common.modes import BehaviourName
from motion_cpu.behaviour.base import BehaviourContext, Suggestion
from motion_cpu.behaviour.facing import FacingBehaviour
from motion_cpu.behaviour.gestures import GestureWorker
from motion_cpu.behaviour.head_servo import HeadServo
from motion_cpu.learning.learner import TrialResult
from motion_cpu.learning.segmentation import Gesture
from motion_cpu.planning.clip import Clip
from motion_cpu.planning.fit import fit_fields


def trial_fields(result: TrialResult, plan_ms: float, source: str) -> dict[str, Any]:
    """A committed trial as its ``trial`` event says it; ``source``: "imitation", or "refine" (interaction's
    background trial on a gesture it answered; the field is not ``kind``, which names the event itself)."""
    plan = result.plan
    fields = {"trial": result.trial_id, "node": result.node, "new": result.is_new, "source": source,
              "quantisation_error": round(result.quantisation_error, 4),
              "fitness": round(plan.fitness, 5), "mean_error_mm": round(plan.mean_error_m * 1000, 2),
              "evaluations": plan.evaluations, "plan_ms": round(plan_ms, 1),
              # plan_ms is the whole trial (its SSGA-2 runs, the fit's timing, the commit); each run's own:
              "ssga2_ms": [round(x * 1000.0, 1) for x in plan.ssga2_s],
              "configurations": int(len(plan.trajectory_rad)), "scale": round(result.scale, 3),
              # eq. 6: started from the node's best so far; this trial's score and the node's after the commit.
              "warm_start": result.warm_start,
              "score": None if result.score is None else round(result.score, 7),
              "best_score": None if result.best_score is None else round(result.best_score, 7)}
    # What the plan gave up to fit the arm at the person's tempo (size, time or nothing), and by how much.
    fields.update(fit_fields(plan, result.arm, result.scale))
    return fields


class ImitationBehaviour(FacingBehaviour):
    """Learns from each gesture and plays what it learned on the imitation arm."""

    name = BehaviourName.IMITATION
    what = "trial"

    def __init__(self, ctx: BehaviourContext, worker: GestureWorker, head: HeadServo, arm: str,
                 cfg: BehaviourConfig) -> None:
        super().__init__(ctx, worker, head, cfg)
        self.arm = arm
        self.last_trial: dict[str, Any] | None = None
        self.reproduced = 0

    def job(self):
        return self._trial

    def enter(self, now_s: float, payload: Any = None) -> None:
        super().enter(now_s, payload)
        if isinstance(payload, Gesture):  # the novel gesture interaction handed over
            self.worker.submit(payload, self.what, self._trial)

    def _trial(self, gesture: Gesture, alive) -> None:
        """The worker's job: learn from the gesture (committed), then reproduce it."""
        current = self.ctx.measured()
        start = [current.get(n) for n in ARM_JOINTS[self.arm]]
        t0 = time.monotonic()
        result = self.worker.learner.trial(gesture, self.arm, None if None in start else np.array(start))
        plan_ms = (time.monotonic() - t0) * 1000
        plan = result.plan
        frames = [gesture.first_frame, gesture.last_frame]  # which gesture: one may wait while this one runs
        self.last_trial = trial_fields(result, plan_ms, "imitation") | {"frames": frames}
        self.ctx.emit("trial", **self.last_trial)
        learned = {"trial": result.trial_id, "node": result.node}
        if not alive():
            self.worker.skip(gesture, f"learned as trial {result.trial_id}, not reproduced: the imitation "
                             "ended before it could play", **learned)
            return
        clip = Clip.of(result.arm, plan.trajectory_rad, getattr(plan, "times_s", None), gesture.duration_s)
        end_s = self.worker.player.play(self.owner, [(clip, 0.0)], self.ctx.clock())
        self.worker.moving()
        if not self.worker.wait_played(end_s, alive):
            self.worker.skip(gesture, f"learned as trial {result.trial_id}, its reproduction stopped: the imitation "
                             "ended while it played", **learned)
            return
        self.reproduced += 1
        played = self.worker.player.last_clips
        self.ctx.emit("reproduced", trial=result.trial_id, node=result.node, frames=frames,
                      duration_s=round(played[0].duration_s if played else clip.duration_s, 3),
                      slowdown=round(self.worker.player.last_slowdown, 3))
        if self.worker.waiting():
            return  # a gesture cut while this trial ran is the next trial; the hand-back follows the last one
        self.suggest(Suggestion(BehaviourName.INTERACTION, f"trial {result.trial_id} learned node {result.node}"))

    def summary(self) -> dict[str, Any]:
        learner = self.worker.learner
        return {"trials": learner.trials, "refinements": learner.refinements,
                "nodes_used": int(np.count_nonzero(learner.som.hits)),
                "gestures": self.worker.segmenter.stats.emitted, "reproduced": self.reproduced,
                "skipped": self.worker.skipped, "wrong_size": self.worker.wrong_size, "last_trial": self.last_trial}
