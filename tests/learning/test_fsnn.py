"""FSNN, eq. (1)-(4): hand-computed small cases."""
import math

import numpy as np
import pytest

from common.config.learning import FsnnConfig
from motion_cpu.learning.fsnn import Fsnn, FsnnError, grid_centres_px


def test_grid_tiles_the_image_row_by_row():
    c = grid_centres_px(5, 160, 120)
    assert c.shape == (25, 2)
    assert np.allclose(c[0], [16, 12]) and np.allclose(c[4], [144, 12]) and np.allclose(c[24], [144, 108])
    assert np.allclose(c[12], [80, 60])  # the centre neuron sits at the image centre


def test_eq3_gaussian_membership():
    net = Fsnn(FsnnConfig(sigma_px=10.0))
    ext = net.external(np.array([80.0 + 3.0, 60.0 + 4.0]))  # 5 px from the centre neuron
    assert ext[12] == pytest.approx(math.exp(-25.0 / 100.0))
    # Neuron 13 is at (112, 60): distance^2 = 29^2 + 4^2.
    assert ext[13] == pytest.approx(math.exp(-(29.0 ** 2 + 16.0) / 100.0))


def test_eq1_eq2_fire_then_refractory_then_recover():
    cfg = FsnnConfig(sigma_px=10.0, threshold=0.7, gamma_syn=0.5, gamma_ref=0.5, refractory_r=1.0)
    net = Fsnn(cfg)
    g = np.array([80.0, 60.0])  # exactly on neuron 12: h_ext = 1
    # t=1: h = tanh(0 + 1 + 0) = 0.7616 >= 0.7 -> spike (eq. 2 uses h, not h_ref).
    p = net.step(g)
    h1 = math.tanh(1.0)
    assert net.h[12] == pytest.approx(h1) and p[12] == 1.0
    # t=2: h_ref = 0.5*0 - 1 = -1; h_syn = 0.5*h1 (+ weights from others: none fired); h = tanh(0.5 h1 + 1 - 1).
    p = net.step(g)
    h2 = math.tanh(0.5 * h1 + 1.0 - 1.0)
    assert net.h_ref[12] == pytest.approx(-1.0)
    assert net.h[12] == pytest.approx(h2) and p[12] == 0.0
    # t=3: no spike at t=2, so h_ref only decays: -0.5; h = tanh(0.5 h2 + 1 - 0.5).
    p = net.step(g)
    h3 = math.tanh(0.5 * h2 + 0.5)
    assert net.h_ref[12] == pytest.approx(-0.5) and net.h[12] == pytest.approx(h3)
    assert p[12] == float(h3 >= 0.7)
    # Far neurons never fire.
    assert p[0] == 0.0


def test_eq4_hebbian_weight_links_consecutive_spikes_only():
    cfg = FsnnConfig(sigma_px=8.0, gamma_wgt=0.5, xi_wgt=1.0, gamma_syn=0.1, refractory_r=2.0)
    net = Fsnn(cfg)
    a, b = net.centres_px[12], net.centres_px[13]
    p1 = net.step(a)
    assert p1[12] == 1.0 and p1.sum() == 1.0
    assert np.all(net.weights == 0.0)  # nothing fired before t=1
    p2 = net.step(b)
    assert p2[13] == 1.0 and p2[12] == 0.0
    # w_{12,13} <- tanh(0.5*0 + 1 * p_13(t) p_12(t-1)) = tanh(1); the reverse link stays 0.
    assert net.weights[12, 13] == pytest.approx(math.tanh(1.0))
    assert net.weights[13, 12] == 0.0
    net.step(np.array([-500.0, -500.0]))  # hand far away: nothing fires, weights only decay
    assert net.weights[12, 13] == pytest.approx(math.tanh(0.5 * math.tanh(1.0)))
    assert np.all(np.diag(net.weights) == 0.0)


def test_eq4_default_weights_remember_a_whole_gesture():
    """gamma_wgt is per step: with the default a link learned at a gesture's start keeps over a
    third of its value after the rest of its 96 resampled steps (0.9 kept 4e-5)."""
    cfg = FsnnConfig(sigma_px=8.0, gamma_syn=0.1, refractory_r=2.0)
    net = Fsnn(cfg)
    net.step(net.centres_px[12])
    net.step(net.centres_px[13])
    w0 = net.weights[12, 13]
    assert w0 > 0.0
    for _ in range(cfg.resample_points - 2):
        net.step(np.array([-500.0, -500.0]))
    assert net.weights[12, 13] > 0.3 * w0


def test_eq4_off_with_a_zero_rate():
    net = Fsnn(FsnnConfig(xi_wgt=0.0))
    net.run(60 + 30 * np.random.default_rng(0).random((60, 2)), learn=True)
    assert np.all(net.weights == 0.0)


def test_weights_feed_the_synaptic_term():
    net = Fsnn(FsnnConfig(gamma_syn=0.5))
    w = np.zeros((25, 25))
    w[12, 0] = 0.4
    net.set_weights(w)
    net.step(net.centres_px[12], learn=False)  # neuron 12 fires
    net.step(np.array([-500.0, -500.0]), learn=False)
    # Neuron 0: h = tanh(gamma_syn*h_prev + w_{12,0} * 1 + ext~0 + 0).
    h_prev = math.tanh(math.exp(-np.sum((net.centres_px[0] - net.centres_px[12]) ** 2) / 24.0 ** 2))
    assert net.h[0] == pytest.approx(math.tanh(0.5 * h_prev + 0.4), abs=1e-9)


def test_run_rejects_bad_paths_and_resets_state():
    net = Fsnn()
    with pytest.raises(FsnnError):
        net.run(np.zeros((5, 3)))
    with pytest.raises(FsnnError):
        net.run(np.array([[1.0, np.nan]]))
    path = np.tile([80.0, 60.0], (10, 1))
    r1 = net.run(path, learn=False)
    r2 = net.run(path, learn=False)
    assert np.array_equal(r1.spikes, r2.spikes) and r1.spikes.sum() > 0


def test_run_views_is_run_with_frozen_weights_side_by_side():
    rng = np.random.default_rng(0)
    net = Fsnn()
    net.run(60 + 30 * rng.random((40, 2)), learn=True)  # some learned weights
    paths = np.stack([60 + 30 * rng.random((30, 2)) for _ in range(3)])
    weights = net.weights.copy()
    batch = net.run_views(paths)
    assert np.array_equal(net.weights, weights)  # nothing learned
    for v in range(3):
        assert np.array_equal(batch[v], net.run(paths[v], learn=False).spikes)
    with pytest.raises(FsnnError):
        net.run_views(paths[0])
