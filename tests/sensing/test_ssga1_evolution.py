"""What SSGA-1's evolution buys over random sampling at the same number of evaluations.

A disc (the glove's mask) moves along a circle; the colour mask may carry speckle. Random
sampling draws the same number of templates on glove-coloured pixels afresh every frame.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from common.config.perception import Ssga1Config
from evaluation.tracking import track_disc
from sensing_cpu.ssga1 import Ssga1

SEEDS = range(4)


def mean_over_seeds(cfg: dict, speckle: float = 0.0, random_sampling: bool = False) -> dict[str, float]:
    runs = []
    for seed in SEEDS:
        c = Ssga1Config(seed=seed, **cfg)
        if random_sampling:
            c = dataclasses.replace(c, immigrants=1.0)
        runs.append(track_disc(Ssga1(c, 1.6, 20.0), seed, speckle, random_sampling))
    return {k: float(np.mean([r[k] for r in runs])) for k in runs[0]}


def test_evolution_places_the_template_on_the_glove():
    """Paper budget (120 individuals, 300 evaluations): the best template's centre within 0.85 px, its size within 0.42."""
    evolved = mean_over_seeds({})
    assert evolved["template_px"] <= 0.85, evolved
    assert evolved["size_px"] <= 0.42, evolved
    # The same budget drawn at random does markedly worse (what the two thresholds separate).
    sampled = mean_over_seeds({}, random_sampling=True)
    assert sampled["template_px"] > 0.95, sampled


def test_evolution_keeps_the_output_under_speckle_at_a_small_budget():
    """100 evaluations per frame, 2 % blue speckle: the refined output's p95 stays under 0.5 px."""
    cfg = {"evaluations_per_frame": 100, "population": 40, "batch": 20}
    evolved = mean_over_seeds(cfg, speckle=0.02)
    assert evolved["out_p95_px"] <= 0.5, evolved
    assert evolved["template_px"] <= 1.2, evolved
