"""One imitative-learning trial per gesture (paper section 2.2, Fig. 3): recognise, plan, remember.

The gesture's hand path goes through the FSNN (eq. 1-4) into the SOM, which names a node
(a new one for a novel gesture); SSGA-2 (eq. 5-7) plans the arm trajectory starting from
that node's best trajectory so far (eq. 6); the maps, the trajectory (if it improved) and
the trial's fitness history are committed in one knowledge-base transaction.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from common.config import Config
from motion_cpu.planning import ssga2
from motion_cpu.planning.fit import plan_within_limits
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
        match = self.som.match(encode_gesture(gesture.path_uv, self.fsnn, self.image_size, learn=False))
        known = bool(self.som.used().any()) and match.quantisation_error <= self.cfg.som.answer_threshold
        return match, (self.kb.node(match.node) if known else None)

    def trial(self, gesture: Gesture, arm: str, start_rad: np.ndarray | None = None) -> TrialResult:
        """Learn from one gesture and plan its reproduction; committed before it returns."""
        x = encode_gesture(gesture.path_uv, self.fsnn, self.image_size, learn=True)
        match = self.som.learn(x)
        best = self.kb.node(match.node)
        times_s = None
        if self.cfg.ssga2.follow_gesture:
            targets, times_s = gesture_targets(gesture.path_uv, gesture.timestamps_s, arm, image_size=self.image_size,
                                               config=self.cfg.ssga2)
        else:
            targets = image_path_to_targets(gesture.path_uv, arm, image_size=self.image_size, config=self.cfg.ssga2)
        initial = None  # eq. 6: a known node's best trajectory, read at this gesture's times
        if best is not None and best.arm == arm and not match.is_new:
            initial = ssga2.resample_trajectory(best.trajectory_rad, best.times_s,
                                                times_s if times_s is not None else np.linspace(0, 1, len(targets)))
        def plan_for(goal: np.ndarray, warm: np.ndarray | None) -> ssga2.PlanResult:
            return ssga2.plan(goal, arm, initial=initial if warm is None else warm, seed=self.trials,
                              evaluations=self.cfg.ssga2.evaluations, population=self.cfg.ssga2.population,
                              start=start_rad, config=self.cfg.ssga2, times_s=times_s)
        if self.cfg.ssga2.fit_to_limits == "shrink" and times_s is not None:
            plan, scale = plan_within_limits(targets, arm, plan_for, self.cfg.ssga2.min_scale,
                                             tolerance=self.cfg.ssga2.timing_tolerance)
        else:
            plan, scale = plan_for(targets, None), 1.0
        if self.kb.array("encoding_version") is None:
            with self.kb.transaction():
                self.kb.put_array("encoding_version", np.array([ENCODING_VERSION]))
        # The node keeps its best reproduction by a size-free score (knowledge_base.reproduction_score):
        # eq. 7 alone grows with the gesture's size, so smaller repetitions would always replace larger ones.
        score = reproduction_score(plan.errors_m, plan.trajectory_rad, scale * path_size_m(targets), self.cfg.ssga2.eta)
        trial_id = self.kb.record_trial(node=match.node, is_new=match.is_new, arm=arm, trajectory_rad=plan.trajectory_rad,
                                        times_s=plan.times_s, fitness=plan.fitness, fitness_history=plan.history,
                                        som_weights=self.som.weights, som_hits=self.som.hits,
                                        fsnn_weights=self.fsnn.weights, score=score)
        self.trials += 1
        log.info("trial %d: node %d (%s), fitness %.4f, mean error %.1f mm, size %.2f", trial_id, match.node,
                 "new" if match.is_new else "known", plan.fitness, plan.mean_error_m * 1000, scale)
        return TrialResult(trial_id, match.node, match.is_new, match.quantisation_error, plan, arm, scale)
