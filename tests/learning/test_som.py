"""SOM: online competitive learning with novelty on synthetic clusters, node allocation, removed keys."""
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


def test_a_known_gesture_moves_its_own_node_only():
    """No neighbourhood: a repetition refines the winner, every other node (used or free) stays."""
    som = Som(2, SomConfig(nodes=4, novelty_threshold=0.5))
    for v in ([1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]):
        som.learn(np.array(v))
    before = som.weights.copy()
    m = som.learn(np.array([0.9, 0.2]))
    assert not m.is_new and m.node == 0
    assert np.allclose(som.weights[0], [0.95, 0.1])  # the mean of its two gestures
    assert np.array_equal(som.weights[1:], before[1:])


@pytest.mark.parametrize("key", ["epochs", "learning_rate", "learning_rate_end", "radius", "radius_end"])
def test_removed_som_keys_are_refused_in_one_line(tmp_path, key):
    from common.config import load_config
    from common.errors import ConfigError

    old = tmp_path / "old.toml"
    old.write_text(f"[som]\n{key} = 1\n")
    with pytest.raises(ConfigError) as err:
        load_config(old, environ={})
    msg = str(err.value)
    assert "\n" not in msg and f"som.{key} was removed" in msg and "delete the key" in msg
    assert not hasattr(SomConfig(), key)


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
