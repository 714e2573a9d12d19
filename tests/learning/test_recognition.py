"""Recognition learning online, as the robot meets gestures: FSNN + SOM, with the $P recognizer as the baseline.

Data come from ``evaluation.synthetic_gestures`` (the sim library and the development letters,
speed profile +-50 % within a gesture, size, place, start point, jitter, noise), never from
the held-out set, whose figures are the benchmark's.
"""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from bench.bench_recognition import BEFORE, dollar_run, online_run  # noqa: E402
from evaluation.synthetic_gestures import (DEV_SHAPES, HandVariation, clustering_scores,  # noqa: E402
                                           library_shapes, shape_dataset)


def test_scores_count_merges_and_splits():
    labels = ["a"] * 4 + ["b"] * 4 + ["c"] * 2
    s = clustering_scores([0, 0, 0, 1, 2, 2, 2, 2, 2, 2], labels)
    assert s["purity"] == pytest.approx(0.8)  # c merged into b's node, a's stray on node 1 is its own
    assert s["own_node"] == {"a": 0.75, "b": 1.0, "c": 0.0} and s["merged"] == ["c"] and s["split"] == ["a"]


@pytest.mark.parametrize("seed", [0, 1])
def test_library_gestures_each_take_a_node_of_their_own_online(seed):
    paths, labels = shape_dataset(library_shapes(), 12, seed, HandVariation())
    r = online_run(paths, labels)
    print(f"library seed {seed}: purity {r['purity']:.3f}, own node {r['own_node']}")
    assert r["purity"] >= 0.97 and r["merged"] == []
    assert min(r["own_node"].values()) >= 0.9, r["own_node"]


def test_development_set_with_near_misses_online():
    shapes = {**library_shapes(), **DEV_SHAPES}
    paths, labels = shape_dataset(shapes, 10, 7, HandVariation())
    r = online_run(paths, labels)
    print(f"dev: purity {r['purity']:.3f}, {r['classes_own_90']}/{r['classes']} own >= 90 %, split {r['split']}")
    assert r["purity"] >= 0.97 and r["merged"] == []
    assert r["classes_own_90"] >= r["classes"] - 1


def test_frame_by_frame_encoding_with_ten_nodes_fails_the_same_data():
    """The settings before speed invariance, on the same library data: the test above can fail."""
    paths, labels = shape_dataset(library_shapes(), 12, 0, HandVariation())
    r = online_run(paths, labels, *BEFORE)
    assert r["purity"] < 0.9 or min(r["own_node"].values()) < 0.9


def test_dollar_p_baseline_cannot_tell_direction():
    paths, labels = shape_dataset(library_shapes(), 8, 0, HandVariation())
    tpl, tpl_labels = shape_dataset(library_shapes(), 1, 50_000, HandVariation())
    r = dollar_run(paths, labels, tpl, tpl_labels)
    print(f"$P accuracy {r['accuracy']:.3f}, per class {r['per_class']}")
    # A point cloud has no order: shapes are found, but cw and ccw circles are confused.
    assert r["per_class"]["up_down"] >= 0.9 and r["per_class"]["figure_eight"] >= 0.9
    assert min(r["per_class"]["circle_cw"], r["per_class"]["circle_ccw"]) < 0.9
    assert np.isfinite(r["ms_per_gesture"])
