"""A knowledge base learned with another encoding or SOM size is refused with a message saying what to do."""
from __future__ import annotations

import numpy as np
import pytest

from common.config import Config
from common.errors import KnowledgeBaseError
from evaluation.known_gestures import seed_knowledge
from motion_cpu.learning.knowledge_base import KnowledgeBase
from motion_cpu.learning.learner import ImitationLearner


def test_a_knowledge_base_reopens_with_what_it_learned(tmp_path):
    cfg = Config()
    cfg.ssga2.evaluations = 1000
    nodes = seed_knowledge(tmp_path, cfg, ("circle_cw",), 2.0)
    with KnowledgeBase(tmp_path, cfg.som.knowledge_file) as kb:
        learner = ImitationLearner(cfg, kb, (160, 120))
        assert learner.trials == 1 and learner.som.hits[nodes[0]] == 1


def test_an_old_encoding_is_refused_with_what_to_do(tmp_path):
    cfg = Config()
    cfg.ssga2.evaluations = 1000
    seed_knowledge(tmp_path, cfg, ("circle_cw",), 2.0)
    with KnowledgeBase(tmp_path, cfg.som.knowledge_file) as kb:
        with kb.transaction():
            kb.put_array("encoding_version", np.array([1]))
        with pytest.raises(KnowledgeBaseError, match="encoding version 1.*hubot kb reset"):
            ImitationLearner(cfg, kb, (160, 120))


def test_another_som_size_is_refused(tmp_path):
    cfg = Config()
    cfg.ssga2.evaluations = 1000
    seed_knowledge(tmp_path, cfg, ("circle_cw",), 2.0)
    cfg.som.nodes = 10
    with KnowledgeBase(tmp_path, cfg.som.knowledge_file) as kb:
        with pytest.raises(KnowledgeBaseError, match="10 .*som.nodes|som.nodes"):
            ImitationLearner(cfg, kb, (160, 120))
