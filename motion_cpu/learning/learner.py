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
from motion_cpu.learning.encoding import encode_gesture, encoding_length
from motion_cpu.learning.fsnn import Fsnn
from motion_cpu.learning.knowledge_base import KnowledgeBase, NodeMotion
from motion_cpu.behaviour.segmentation import Gesture
from motion_cpu.learning.som import Match, Som
from motion_cpu.planning.targets import image_path_to_targets

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrialResult:
    """What one trial learned: the SOM node, whether it was new, the plan and the trial's row id."""

    trial_id: int
    node: int
    is_new: bool
    quantisation_error: float
    plan: ssga2.PlanResult
    arm: str


class ImitationLearner:
    """FSNN + SOM + SSGA-2 over a knowledge base; restores the maps the knowledge base holds."""

    def __init__(self, cfg: Config, kb: KnowledgeBase, image_size: tuple[int, int]) -> None:
        self.cfg, self.kb, self.image_size = cfg, kb, image_size
        self.fsnn = Fsnn(cfg.fsnn, image_size)
        self.som = Som(encoding_length(cfg.fsnn.grid), cfg.som)
        weights, hits, fsnn_w = kb.array("som_weights"), kb.array("som_hits"), kb.array("fsnn_weights")
        if weights is not None and hits is not None:
            self.som.set_state(weights, hits)
        if fsnn_w is not None:
            self.fsnn.set_weights(fsnn_w)
        self.trials = len(kb.trials())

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
        initial = best.trajectory_rad if best is not None and best.arm == arm and not match.is_new else None
        targets = image_path_to_targets(gesture.path_uv, arm, image_size=self.image_size, config=self.cfg.ssga2)
        plan = ssga2.plan(targets, arm, initial=initial, seed=self.trials, evaluations=self.cfg.ssga2.evaluations,
                          population=self.cfg.ssga2.population, start=start_rad, config=self.cfg.ssga2)
        trial_id = self.kb.record_trial(node=match.node, is_new=match.is_new, arm=arm, trajectory_rad=plan.trajectory_rad,
                                        fitness=plan.fitness, fitness_history=plan.history,
                                        som_weights=self.som.weights, som_hits=self.som.hits,
                                        fsnn_weights=self.fsnn.weights)
        self.trials += 1
        log.info("trial %d: node %d (%s), fitness %.4f, mean error %.1f mm", trial_id, match.node,
                 "new" if match.is_new else "known", plan.fitness, plan.mean_error_m * 1000)
        return TrialResult(trial_id, match.node, match.is_new, match.quantisation_error, plan, arm)
