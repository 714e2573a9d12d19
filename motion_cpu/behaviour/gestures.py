"""Gestures in the motion process: the hand stream becomes gestures, and the robot answers them.

Gestures are cut from ``hubot/sensing/hand`` by the segmenter while the behaviour is
``imitation`` or ``interaction``. Under imitation each gesture is a learning trial (recognise,
plan with SSGA-2, store) and the arm plays the plan; under interaction the gesture is only
recognised, and a known one is answered with the best motion learned for its node. The work
runs on a worker thread (SSGA-2 takes tens of ms, playback seconds); a gesture that ends while
the robot is busy waits, and a newer one replaces it (the skipped one is counted).
"""
from __future__ import annotations

import logging
import queue
import threading
import time
from typing import Callable

import numpy as np

from common.joints import ARM_JOINTS
from common.messages import HandSample
from motion_cpu.learning.learner import ImitationLearner
from motion_cpu.behaviour.segmentation import Gesture, GestureSegmenter
from motion_cpu.playback import Player

log = logging.getLogger(__name__)


class GestureBehaviour:
    """Segments the hand stream while imitating or interacting, and learns from or answers each gesture."""

    def __init__(self, learner: ImitationLearner, segmenter: GestureSegmenter, player: Player, arm: str,
                 behaviour: Callable[[], str | None], measured: Callable[[], dict[str, float | None]],
                 emit: Callable[..., None]) -> None:
        self.learner, self.segmenter, self.player, self.arm = learner, segmenter, player, arm
        self._behaviour, self._measured, self._emit = behaviour, measured, emit
        self._queue: queue.Queue[tuple[str, Gesture]] = queue.Queue(maxsize=1)
        self._stop = threading.Event()
        self.skipped = 0
        self.wrong_size = 0
        self.last_trial: dict | None = None
        self.answered = 0
        self._worker = threading.Thread(target=self._run, name="imitation", daemon=True)
        self._worker.start()

    def on_hand(self, obs: HandSample) -> None:
        """Feed one hand observation; a finished gesture is queued with the behaviour it ended in."""
        mode = self._behaviour()
        if mode not in ("imitation", "interaction"):
            if self.segmenter.active:
                self.segmenter.flush()
            return
        if (obs.width, obs.height) != self.learner.image_size:
            self.wrong_size += 1
            if self.wrong_size == 1:
                log.warning("hand observations are %dx%d but learning is set up for %dx%d "
                            "(segmentation.image_width_px/height_px): ignoring them",
                            obs.width, obs.height, *self.learner.image_size)
            return
        gesture = self.segmenter.feed(obs)
        if gesture is None:
            return
        # One gesture waits while a trial is planned or played; a newer one replaces it.
        try:
            _, stale = self._queue.get_nowait()
        except queue.Empty:
            stale = None
        if stale is not None:
            self.skipped += 1
            self._emit("gesture_skipped", reason="a newer gesture ended while the robot was busy",
                       frames=[stale.first_frame, stale.last_frame])
        self._queue.put_nowait((mode, gesture))

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                mode, gesture = self._queue.get(timeout=0.2)
            except queue.Empty:
                continue
            self._emit("gesture", behaviour=mode, frames=[gesture.first_frame, gesture.last_frame],
                       duration_s=round(gesture.duration_s, 2), samples=len(gesture.path_uv))
            try:
                (self._trial if mode == "imitation" else self._answer)(gesture)
            except Exception:  # a failure must not end the behaviour; the knowledge base rolled a trial back
                log.exception("%s of a gesture failed", mode)
                self._emit("trial_failed" if mode == "imitation" else "answer_failed",
                           frames=[gesture.first_frame, gesture.last_frame])

    def _trial(self, gesture: Gesture) -> None:
        """Imitation: learn from the gesture and play the plan."""
        current = self._measured()
        start = [current[n] for n in ARM_JOINTS[self.arm]]
        t0 = time.monotonic()
        result = self.learner.trial(gesture, self.arm, None if None in start else np.array(start))
        plan_ms = (time.monotonic() - t0) * 1000
        self.last_trial = {"trial": result.trial_id, "node": result.node, "new": result.is_new,
                           "quantisation_error": round(result.quantisation_error, 4),
                           "fitness": round(result.plan.fitness, 5),
                           "mean_error_mm": round(result.plan.mean_error_m * 1000, 2),
                           "evaluations": result.plan.evaluations, "plan_ms": round(plan_ms, 1)}
        self._emit("trial", **self.last_trial)
        self._play(result.arm, result.plan.trajectory_rad, gesture.duration_s, current)
        self._emit("reproduced", trial=result.trial_id, node=result.node)

    def _answer(self, gesture: Gesture) -> None:
        """Interaction: recognise the gesture; a known one is answered with its node's best motion."""
        match, motion = self.learner.answer(gesture)
        qe = round(match.quantisation_error, 4)
        if motion is None:
            self._emit("unknown_gesture", nearest_node=match.node, quantisation_error=qe)
            return
        self._emit("recognised", node=match.node, quantisation_error=qe, arm=motion.arm)
        self._play(motion.arm, motion.trajectory_rad, gesture.duration_s, self._measured())
        self.answered += 1
        self._emit("answered", node=match.node)

    def _play(self, arm: str, trajectory_rad: np.ndarray, duration_s: float, current: dict) -> None:
        """Play a trajectory and wait until it has been played (or the behaviour stops)."""
        end_s = self.player.play(arm, trajectory_rad, duration_s, time.monotonic(),
                                 {k: v for k, v in current.items() if v is not None})
        while self.player.playing and time.monotonic() < end_s + 1.0 and not self._stop.wait(0.05):
            pass

    def summary(self) -> dict:
        """For hubot/motion/state."""
        used = int(np.count_nonzero(self.learner.som.hits))
        return {"trials": self.learner.trials, "nodes_used": used, "gestures": self.segmenter.stats.emitted,
                "answered": self.answered, "skipped": self.skipped, "wrong_size": self.wrong_size, "playing": self.player.playing, "last_trial": self.last_trial}

    def close(self) -> None:
        """Stop the worker (joined with a deadline); a trial being committed finishes first."""
        self._stop.set()
        self.player.stop()
        self._worker.join(timeout=5.0)
