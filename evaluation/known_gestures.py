"""Knowledge learned offline, so a test or benchmark can start the motion process already knowing gestures."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from common.config import Config
from evaluation.synthetic_gestures import gesture_dataset
from motion_cpu.learning.segmentation import Gesture
from motion_cpu.learning.knowledge_base import KnowledgeBase
from motion_cpu.learning.learner import ImitationLearner


def shape(name: str, seed: int) -> np.ndarray:
    """One varied repetition (n, 2) in pixels of a library gesture, with little noise."""
    paths, _ = gesture_dataset(repetitions=1, seed=seed, names=(name,), noise_px=0.3, offset_px=2.0)
    return paths[0]


def seed_knowledge(data_dir: str | Path, cfg: Config, names: tuple[str, ...], duration_s: float,
                   arm: str = "right") -> list[int]:
    """Learn one repetition of each named gesture into the knowledge base in ``data_dir``; their nodes."""
    nodes = []
    with KnowledgeBase(data_dir, cfg.som.knowledge_file) as kb:
        learner = ImitationLearner(cfg, kb, (cfg.segmentation.image_width_px, cfg.segmentation.image_height_px))
        for k, name in enumerate(names):
            path = shape(name, k)
            gesture = Gesture(path, np.linspace(0.0, duration_s, len(path)), 0, len(path) - 1)
            nodes.append(learner.trial(gesture, arm).node)
    return nodes
