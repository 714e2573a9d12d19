"""One imitative-learning trial per gesture (paper section 2.2, Fig. 3): recognise, plan, remember.

The gesture's hand path goes through the FSNN (eq. 1-4) into the SOM, which names a node
(a new one for a novel gesture); SSGA-2 (eq. 5-7) plans the arm trajectory starting from
that node's best trajectory so far (eq. 6); the maps, the trajectory (if it improved) and
the trial's fitness history are committed in one knowledge-base transaction.

Thread-safe: interaction's background refinement (``trial(..., known_only=True)``) runs beside
the worker that answers. One lock guards the maps and the knowledge base (encoding and the SOM's
step, the commit); SSGA-2's planning, the long part, runs outside it.
"""
from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np

from common.config import Config
from common.config.learning import Ssga2Config
from motion_cpu.planning import ssga2
from motion_cpu.planning import placement
from motion_cpu.planning.fit import plan_within_limits, size_floor
from motion_cpu.learning.encoding import encode_gesture, encoding_length
from motion_cpu.learning.fsnn import Fsnn
from common.errors import KnowledgeBaseError
from motion_cpu.learning.knowledge_base import KnowledgeBase, NodeMotion, path_size_m, reproduction_score
from motion_cpu.learning.segmentation import Gesture
from motion_cpu.learning.som import Match, Som
from motion_cpu.planning.targets import gesture_targets, image_path_to_targets

log = logging.getLogger(__name__)

#: What the stored maps mean: bump when the encoding or the SOM changes, so an old knowledge base is
#: refused with a clear message instead of being matched against gestures it cannot compare with.
#: 2: arc-length resampled, view-averaged encoding and a 32-node SOM (docs/learning.md).
ENCODING_VERSION = 2


@dataclass(frozen=True)
class TrialResult:
    """What one trial learned: the SOM node, whether it was new, the plan and the trial's row id."""

    trial_id: int
    node: int
    is_new: bool
    quantisation_error: float
    plan: ssga2.PlanResult
    arm: str
    #: Size of the planned gesture against the demonstrated one (< 1: shrunk to fit the joint limits).
    scale: float = 1.0
    #: Whether SSGA-2 started from the node's best trajectory so far (eq. 6), not the neutral pose.
    warm_start: bool = False
    #: This trial's size-free score and the node's stored one after the commit (the better of the two).
    score: float | None = None
    best_score: float | None = None


def plan_trial(s2: Ssga2Config, image_size: tuple[int, int], path_uv: np.ndarray, timestamps_s: np.ndarray, arm: str,
               best_rad: np.ndarray | None, best_times_s: np.ndarray | None, start_rad: np.ndarray | None,
               seed: int) -> tuple[ssga2.PlanResult, float, np.ndarray]:
    """A trial's planning, pure (no maps, no knowledge base): the gesture's targets, SSGA-2 from ``best_rad``
    (eq. 6; None: the neutral pose) fitted to the joint limits. (plan, scale, targets)."""
    times_s = None
    if s2.follow_gesture:
        targets, times_s = gesture_targets(path_uv, timestamps_s, arm, image_size=image_size, config=s2)
    else:
        targets = image_path_to_targets(path_uv, arm, image_size=image_size, config=s2)
    initial = None  # eq. 6: a known node's best trajectory, read at this gesture's times
    if best_rad is not None:
        initial = ssga2.resample_trajectory(best_rad, best_times_s,
                                            times_s if times_s is not None else np.linspace(0, 1, len(targets)))
        if s2.place_for_tempo:  # drawn where the node's best was drawn (it may have been moved for the tempo)
            targets = placement.where_drawn(arm, initial, targets, s2.target_plane_x_m, s2.reach_margin_m)

    ssga2_s: list[float] = []  # each SSGA-2 run's wall time: the trial event's ssga2_ms and plans

    def plan_for(goal: np.ndarray, warm: np.ndarray | None) -> ssga2.PlanResult:
        t0 = time.perf_counter()
        try:
            return ssga2.plan(goal, arm, initial=initial if warm is None else warm, seed=seed,
                              evaluations=s2.evaluations, population=s2.population,
                              start=start_rad, config=s2, times_s=times_s)
        finally:
            ssga2_s.append(time.perf_counter() - t0)
    if times_s is not None:
        place = placement.placer(arm, s2.target_plane_x_m, s2.reach_margin_m) if s2.place_for_tempo else None
        plan, scale = plan_within_limits(targets, arm, plan_for, size_floor(targets, s2.min_scale, s2.min_size_cm / 100.0),
                                         tolerance=s2.timing_tolerance, keep_size=s2.fit_to_limits == "slow",
                                         place=place)
    else:
        plan, scale = plan_for(targets, None), 1.0
    return replace(plan, ssga2_s=tuple(ssga2_s)), scale, targets


class ImitationLearner:
    """FSNN + SOM + SSGA-2 over a knowledge base; restores the maps the knowledge base holds."""

    def __init__(self, cfg: Config, kb: KnowledgeBase, image_size: tuple[int, int]) -> None:
        self.cfg, self.kb, self.image_size = cfg, kb, image_size
        self.fsnn = Fsnn(cfg.fsnn, image_size)
        self.som = Som(encoding_length(cfg.fsnn.grid), cfg.som)
        weights, hits, fsnn_w = kb.array("som_weights"), kb.array("som_hits"), kb.array("fsnn_weights")
        if weights is not None and hits is not None:
            self._check_compatible(weights)
            self.som.set_state(weights, hits)
        if fsnn_w is not None:
            self.fsnn.set_weights(fsnn_w)
        self.trials = len(kb.trials())
        #: Seeds trials in order (the n-th trial of a knowledge base plans with seed n), also when two overlap.
        self.next_seed = self.trials
        #: Trials of this run that refined a known node in the background (``known_only``).
        self.refinements = 0
        self._lock = threading.RLock()

    def _check_compatible(self, weights: np.ndarray) -> None:
        """Refuse a knowledge base learned with another encoding or SOM size, saying what to do."""
        stored = self.kb.array("encoding_version")
        version = None if stored is None else int(np.asarray(stored).ravel()[0])
        problem = None
        if version != ENCODING_VERSION:
            problem = (f"its maps were learned with encoding version {version or 1}, this controller uses "
                       f"{ENCODING_VERSION}")
        elif weights.shape != self.som.weights.shape:
            problem = f"its SOM has {weights.shape[0]} nodes, the config asks for {self.som.weights.shape[0]} (som.nodes)"
        if problem:
            raise KnowledgeBaseError(
                f"the knowledge base in {self.kb.path} cannot be used: {problem}. Keep it aside "
                f"(`hubot kb export FILE`), then start afresh with `hubot kb reset`, or point motion.data_dir elsewhere")

    def answer(self, gesture: Gesture) -> tuple[Match, NodeMotion | None]:
        """Interaction: the SOM's match for a gesture (nothing is learned) and, if it is known, its best motion."""
        with self._lock:
            match = self.som.match(encode_gesture(gesture.path_uv, self.fsnn, self.image_size, learn=False))
            known = bool(self.som.used().any()) and match.quantisation_error <= self.cfg.som.answer_threshold
            return match, (self.kb.node(match.node) if known else None)

    def _learn_maps(self, gesture: Gesture, known_only: bool) -> tuple[Match, NodeMotion | None, int] | None:
        """Eq. 4 and the SOM's step for one gesture: (match, the node's best so far, seed); under the lock.

        With ``known_only`` a gesture the SOM would give a new node changes nothing: None.
        """
        with self._lock:
            fsnn_before = self.fsnn.weights.copy() if known_only else None
            x = encode_gesture(gesture.path_uv, self.fsnn, self.image_size, learn=True)
            if known_only and self.som.match(x).is_new:
                self.fsnn.set_weights(fsnn_before)
                return None
            match = self.som.learn(x)
            seed, self.next_seed = self.next_seed, self.next_seed + 1
            return match, self.kb.node(match.node), seed

    def trial(self, gesture: Gesture, arm: str, start_rad: np.ndarray | None = None, *,
              known_only: bool = False, run_plan: Callable[..., Any] | None = None) -> TrialResult | None:
        """Learn from one gesture and plan its reproduction; committed before it returns.

        ``run_plan(plan_trial, *args)``, if given, runs the planning elsewhere (interaction's refinement:
        in the planning process, ``planning_process.py``, off this process's GIL).

        ``known_only`` (interaction's refinement of a gesture it answered): only a gesture the SOM
        takes for one of its nodes (quantisation error within ``som.novelty_threshold``) is learned;
        another returns None and changes nothing.
        """
        learned = self._learn_maps(gesture, known_only)
        if learned is None:
            return None
        match, best, seed = learned
        # eq. 6: a known node's best trajectory is the initial population's centre (None: the neutral pose).
        warm = best is not None and best.arm == arm and not match.is_new
        args = (self.cfg.ssga2, self.image_size, gesture.path_uv, gesture.timestamps_s, arm,
                best.trajectory_rad if warm else None, best.times_s if warm else None, start_rad, seed)
        plan, scale, targets = plan_trial(*args) if run_plan is None else run_plan(plan_trial, *args)
        initial = best.trajectory_rad if warm else None
        # The node keeps its best reproduction by a size-free score (knowledge_base.reproduction_score):
        # eq. 7 alone grows with the gesture's size, so smaller repetitions would always replace larger ones.
        score = reproduction_score(plan.errors_m, plan.trajectory_rad, scale * path_size_m(targets), self.cfg.ssga2.eta)
        with self._lock:  # the maps as they are now (another trial may have stepped them meanwhile)
            if self.kb.array("encoding_version") is None:
                with self.kb.transaction():
                    self.kb.put_array("encoding_version", np.array([ENCODING_VERSION]))
            trial_id = self.kb.record_trial(node=match.node, is_new=match.is_new, arm=arm,
                                            trajectory_rad=plan.trajectory_rad, times_s=plan.times_s,
                                            fitness=plan.fitness, fitness_history=plan.history,
                                            som_weights=self.som.weights, som_hits=self.som.hits,
                                            fsnn_weights=self.fsnn.weights, score=score)
            self.trials += 1
            self.refinements += int(known_only)
            stored = self.kb.node(match.node)
        log.info("trial %d: node %d (%s), fitness %.4f, mean error %.1f mm, size %.2f", trial_id, match.node,
                 "new" if match.is_new else "known", plan.fitness, plan.mean_error_m * 1000, scale)
        return TrialResult(trial_id, match.node, match.is_new, match.quantisation_error, plan, arm, scale,
                           warm_start=initial is not None, score=score,
                           best_score=None if stored is None else stored.score)
