"""SOM: competitive learning on synthetic clusters, novelty, online allocation."""
import numpy as np
import pytest

from common.config.learning import SomConfig
from motion_cpu.learning.som import Som, SomError
from evaluation.synthetic_gestures import node_agreement


def clusters(rng, k=4, per=25, dim=12, spread=0.05):
    centres = rng.standard_normal((k, dim))
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    x = np.repeat(centres, per, axis=0) + spread * rng.standard_normal((k * per, dim))
    return x, np.repeat(np.arange(k), per), centres


def test_batch_training_separates_clusters_and_shrinks_error():
    rng = np.random.default_rng(0)
    x, labels, centres = clusters(rng)
    som = Som(12, SomConfig(nodes=6, epochs=30), seed=1)
    qe_before = np.mean([som.match(v).quantisation_error for v in x])
    som.train(x, np.random.default_rng(2))
    qe_after = np.mean([som.match(v).quantisation_error for v in x])
    assert qe_after < 0.3 * qe_before
    nodes = [som.match(v).node for v in x]
    share, distinct = node_agreement(nodes, labels.tolist())
    assert distinct and share >= 0.95
    # Nodes map onto the cluster centres.
    for c in centres:
        assert np.min(np.linalg.norm(som.weights - c, axis=1)) < 0.1


def test_neighbourhood_pulls_map_neighbours_with_radius():
    som = Som(2, SomConfig(nodes=5, radius=1.0, radius_end=1.0, learning_rate=0.5, learning_rate_end=0.5, epochs=1))
    som.weights[:] = 0.0
    som.train(np.array([[1.0, 0.0]]), np.random.default_rng(0), epochs=1)
    moved = som.weights[:, 0]
    # All nodes tie, so node 0 wins; the others follow by the Gaussian of their map distance.
    assert np.allclose(moved, 0.5 * np.exp(-np.arange(5) ** 2 / 2.0))


def test_online_learning_gives_new_gestures_free_nodes():
    rng = np.random.default_rng(3)
    x, labels, _ = clusters(rng, k=3, per=10, spread=0.03)
    som = Som(12, SomConfig(nodes=5, novelty_threshold=0.4))
    order = rng.permutation(len(x))
    new = [som.learn(x[i]).is_new for i in order]
    assert sum(new) == 3  # one per cluster, at its first appearance
    assert som.used().sum() == 3
    nodes = [som.match(v).node for v in x]
    assert node_agreement(nodes, labels.tolist()) == (1.0, True)
    # Something unlike every cluster is new by quantisation error.
    odd = -x.mean(axis=0)
    assert som.match(odd / np.linalg.norm(odd)).is_new


def test_full_map_reuses_least_used_node():
    som = Som(3, SomConfig(nodes=2, novelty_threshold=0.1))
    som.learn(np.array([1.0, 0, 0]))
    som.learn(np.array([1.0, 0, 0]))
    som.learn(np.array([0, 1.0, 0]))
    m = som.learn(np.array([0, 0, 1.0]))
    assert m.is_new and m.node == 1  # node 0 was selected twice, node 1 once


def test_bad_input_and_state():
    som = Som(3, SomConfig(nodes=10))
    with pytest.raises(SomError):
        som.match(np.zeros(4))
    with pytest.raises(SomError):
        som.learn(np.array([np.nan, 0, 0]))
    with pytest.raises(SomError):
        som.set_state(np.zeros((3, 3)), np.zeros(10))
    som.set_state(np.ones((10, 3)), np.arange(10))
    assert som.used().sum() == 9


def test_a_node_is_the_mean_of_its_first_repetitions():
    """The first repetition of a gesture does not fix its node: the next ones average in (rate 1/(n+1))."""
    rng = np.random.default_rng(5)
    centre = np.array([1.0, 0.0, 0.0, 0.0])
    reps = centre + 0.1 * rng.standard_normal((4, 4))
    som = Som(4, SomConfig(nodes=3, novelty_threshold=0.5, answer_threshold=0.5, online_rate=0.2))
    nodes = {som.learn(x).node for x in reps}
    assert len(nodes) == 1
    node = nodes.pop()
    assert np.allclose(som.weights[node], reps.mean(axis=0))  # 4 <= 1 / online_rate repetitions: the plain mean
    assert np.linalg.norm(som.weights[node] - centre) < np.linalg.norm(reps[0] - centre)
