"""Interaction with the person (paper section 4): recognise each gesture; answer a known one with its
node's learned motion on both arms (``reproduction.py``); a novel one is offered to imitation.

Recognition starts as soon as the hand comes to rest (the worker's look-ahead); when the
segmenter then ends that very gesture, its answer starts without recognising it again.

A known gesture is also a learning trial (``behaviour.refine_known``): once its answer has been
played, the worker's background thread refines its SOM node and plans it again with SSGA-2 from
the node's best trajectory (eq. 6), committed as imitation commits a trial and announced by a
``trial`` event with ``source = "refine"``. The answer never waits for it; the planning runs in the
planning process (``learning/planning_process.py``), off this process's GIL. So the paper's trial loop
(Figs. 8 and 11: the same node selected as the person repeats, its fitness improving) runs in the
default story too, not only under a pinned ``imitation``.

The head keeps the person centred while it runs. Under ``auto`` the coordinator follows the
suggestions: a novel gesture -> an imitation trial on that very gesture; the person lost -> search.
"""
from __future__ import annotations

import time
from typing import Any

import numpy as np

from common.config.behaviour import BehaviourConfig
from common.modes import BehaviourName
from motion_cpu.behaviour.base import BehaviourContext, Suggestion
from motion_cpu.behaviour.facing import FacingBehaviour
from motion_cpu.behaviour.gestures import GestureWorker
from motion_cpu.behaviour.head_servo import HeadServo
from motion_cpu.behaviour.imitation import trial_fields
from motion_cpu.behaviour.reproduction import ReproductionPolicy
from motion_cpu.learning.segmentation import Gesture
from motion_cpu.planning.clip import Clip
from motion_cpu.planning.timing import Timing, time_clip


def at_tempo(times_s: np.ndarray | None, duration_s: float, tempo_range: float) -> np.ndarray | None:
    """A learned motion's times stretched to a gesture of ``duration_s``, within 1/range .. range of the learned tempo."""
    if times_s is None or len(times_s) < 2 or times_s[-1] <= 0.0 or duration_s <= 0.0:
        return times_s
    stretch = float(np.clip(duration_s / times_s[-1], 1.0 / tempo_range, tempo_range))
    return np.asarray(times_s, dtype=float) * stretch


def answer_timing(motion: Any, duration_s: float, tempo_range: float) -> Timing:
    """A stored motion at the tempo of a gesture of ``duration_s``, timed against the joints' limits.

    Cached by motion and tempo (``planning/timing.py``): the look-ahead times it while the hand
    rests, so the answer at the gesture's end finds it done.
    """
    times_s = at_tempo(getattr(motion, "times_s", None), duration_s, tempo_range)
    return time_clip(Clip.of(motion.arm, motion.trajectory_rad, times_s, duration_s))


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
        #: Background refinements of answered gestures: committed, and not learned (the SOM took them for new).
        self.refined = 0
        self.refine_skipped = 0
        self.last_refinement: dict[str, Any] | None = None

    def enter(self, now_s: float, payload: Any = None) -> None:
        self._ahead = None  # knowledge may have grown since
        super().enter(now_s, payload)

    def job(self):
        return self._answer

    def ahead(self):
        return self._recognise_ahead

    def _recognise_ahead(self, gesture: Gesture) -> None:
        """The worker's look-ahead: recognise the gesture the segmenter expects to end, and time its motion."""
        match, motion = self.worker.learner.answer(gesture)
        if motion is not None:
            answer_timing(motion, gesture.duration_s, self.cfg.answer_tempo_range)  # now, while the hand rests
        self._ahead = (gesture, match, motion)

    def _recognise(self, gesture: Gesture):
        """The SOM's match, the node's motion, and whether the look-ahead had them (it saw this very gesture)."""
        ahead, self._ahead = self._ahead, None
        if ahead is not None and _same(ahead[0], gesture):
            self.recognised_ahead += 1
            return ahead[1], ahead[2], True
        return (*self.worker.learner.answer(gesture), False)

    def _answer(self, gesture: Gesture, alive) -> None:
        """The worker's job: recognise, then answer with both arms or offer the gesture to imitation.

        A known gesture is then refined in the background (``behaviour.refine_known``), after its answer.
        """
        motion = self._answer_now(gesture, alive)
        if motion is not None and self.cfg.refine_known:
            self.worker.background("refine", lambda: self._refine(gesture, motion))

    def _refine(self, gesture: Gesture, motion: Any) -> None:
        """The background trial on an answered gesture: the SOM's step for its node, SSGA-2 from the node's best (eq. 6)."""
        t0 = time.monotonic()
        result = self.worker.learner.trial(gesture, motion.arm, None, known_only=True,
                                           run_plan=self.worker.plan_elsewhere)
        plan_ms = (time.monotonic() - t0) * 1000
        frames = [gesture.first_frame, gesture.last_frame]
        if result is None:
            self.refine_skipped += 1
            self.ctx.emit("refine_skipped", node=motion.node, frames=frames,
                          reason="answered with its nearest node's motion, but farther than som.novelty_threshold "
                                 "from it: not learned in the background")
            return
        self.refined += 1
        self.last_refinement = trial_fields(result, plan_ms, "refine") | {"answered_node": motion.node,
                                                                           "frames": frames}
        self.ctx.emit("trial", **self.last_refinement)

    def _answer_now(self, gesture: Gesture, alive) -> Any:
        """Recognise and answer; the node's motion once the gesture was recognised as known (None: novel)."""
        t0 = time.perf_counter()
        match, motion, ahead = self._recognise(gesture)
        t1 = time.perf_counter()
        qe = round(match.quantisation_error, 4)
        frames = [gesture.first_frame, gesture.last_frame]  # which gesture each event is about
        if motion is None:
            self.unknown += 1
            self.ctx.emit("unknown_gesture", nearest_node=match.node, quantisation_error=qe, frames=frames)
            self.suggest(Suggestion(BehaviourName.IMITATION,
                                    f"novel gesture (nearest node {match.node}, quantisation error {qe})",
                                    payload=gesture))
            return None
        # At this gesture's tempo, timed against the limits (by the look-ahead, as a rule); the other
        # arm's clips are its mirror images, timed alike, so the player plays them as they are.
        timing = answer_timing(motion, gesture.duration_s, self.cfg.answer_tempo_range)
        clip = timing.clip
        answer, clips = self.policy.clips(self.policy.choose(match.node), match.node, clip)
        recognised = {"node": match.node, "quantisation_error": qe, "arm": motion.arm, "answer": answer,
                      "frames": frames}
        if not alive():
            self.ctx.emit("recognised", **recognised)
            self.worker.skip(gesture, f"recognised as node {match.node}, not answered: the interaction ended first",
                             node=match.node)
            return motion
        end_s = self.worker.player.play(self.owner, clips, self.ctx.clock())
        t2 = time.perf_counter()
        # Said once the arm has its clips: publishing the event is not on the way to the first command.
        self.ctx.emit("recognised", **recognised)
        self.worker.moving()
        self.last_answer = {"node": match.node, "answer": answer, "frames": frames,
                            "arms": [c.arm for c, _ in clips], "delays_s": [round(d * self.worker.player.last_slowdown, 3) for _, d in clips],
                            "duration_s": round(self._played_s(clip), 3),
                            "slowdown": round(self.worker.player.last_slowdown, 3),
                            # What the answer gives up in time at the person's current tempo (its size was
                            # fitted when it was learned): the arm's largest lag behind the person's clock.
                            **self._timing_fields(timing),
                            "approach_s": round(self.worker.player.last_approach_s, 3),
                            # Where the time to the first command went: queue to worker, recognition (none
                            # left if the look-ahead recognised the gesture while the hand rested), clips.
                            "latency_ms": {"queued": None if self.worker.last_wait_ms is None
                                           else round(self.worker.last_wait_ms, 2),
                                           "recognise": round((t1 - t0) * 1e3, 2), "recognised_ahead": ahead,
                                           "prepare": round((t2 - t1) * 1e3, 2)}}
        self.ctx.emit("answering", **self.last_answer)
        if not self.worker.wait_played(end_s, alive):
            self.worker.skip(gesture, f"recognised as node {match.node}, its answer stopped: the interaction ended "
                             "while it played", node=match.node)
            return motion
        self.answered += 1
        self.ctx.emit("answered", node=match.node, answer=answer, frames=frames)
        return motion

    def _played_s(self, clip: Clip) -> float:
        """How long the answer's own motion (its first clip) plays, as the player timed it."""
        played = getattr(self.worker.player, "last_clips", None)
        return played[0].duration_s if played else clip.duration_s * self.worker.player.last_slowdown

    def _timing_fields(self, answer: Timing) -> dict[str, Any]:
        timing = [answer, *getattr(self.worker.player, "last_timing", [])]
        late = max(t.lateness for t in timing)
        return {"too_fast": round(max(t.too_fast for t in timing), 3), "lateness": round(late, 3),
                "gave_up": "time" if late > self.worker.learner.cfg.ssga2.timing_tolerance else "nothing"}

    def summary(self) -> dict[str, Any]:
        return {"answered": self.answered, "unknown": self.unknown, "recognised_ahead": self.recognised_ahead,
                "last_answer": self.last_answer, "refined": self.refined, "refine_skipped": self.refine_skipped,
                "refine_dropped": self.worker.background_dropped, "last_refinement": self.last_refinement,
                "head": self.head.summary() if hasattr(self.head, "summary") else {}}


def _same(a: Gesture, b: Gesture) -> bool:
    """The same samples (path and times) and frames."""
    return (a.first_frame == b.first_frame and a.last_frame == b.last_frame
            and np.array_equal(a.timestamps_s, b.timestamps_s) and np.array_equal(a.path_uv, b.path_uv))
