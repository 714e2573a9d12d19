"""The fuzzy spiking neural network (FSNN) of the paper's section 2.2, eq. (1)-(4).

N = grid x grid neurons whose centres tile the image; each gets the hand position through a
Gaussian membership (eq. 3), integrates it with a synaptic and a refractory term (eq. 1), fires
when its internal state reaches its threshold (eq. 2), and learns Hebbian weights between
neurons that fire one frame apart (eq. 4). Vectorised over neurons.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.config.learning import FsnnConfig
from common.errors import HubotError


class FsnnError(HubotError):
    """Bad input to the FSNN (shape, non-finite positions, weights of the wrong size)."""


def grid_centres_px(grid: int, width_px: float, height_px: float) -> np.ndarray:
    """Neuron centres c_i (N, 2) in pixels: the middles of a grid x grid tiling of the image, row by row."""
    u = (np.arange(grid) + 0.5) * width_px / grid
    v = (np.arange(grid) + 0.5) * height_px / grid
    uu, vv = np.meshgrid(u, v)
    return np.stack([uu.ravel(), vv.ravel()], axis=-1)


@dataclass
class FsnnRun:
    """What one gesture did to the network."""

    spikes: np.ndarray     # (T, N) of 0/1: p_i(t), eq. (2)
    potential: np.ndarray  # (T, N): h_i(t), eq. (1)


class Fsnn:
    """The network's state (h, h^ref, the last spikes) and its Hebbian weights w_ji (eq. 4)."""

    def __init__(self, config: FsnnConfig = FsnnConfig(), image_size: tuple[int, int] = (160, 120)):
        self.config = config
        self.centres_px = grid_centres_px(config.grid, *image_size)
        self.n = len(self.centres_px)
        #: w[j, i] is the weight from neuron j to neuron i; the diagonal stays 0 (eq. 1 sums j != i).
        self.weights = np.zeros((self.n, self.n))
        self.reset()

    def reset(self) -> None:
        """Forget the dynamic state (not the weights): the network before a new gesture."""
        self.h = np.zeros(self.n)
        self.h_ref = np.zeros(self.n)
        self.p = np.zeros(self.n)

    def external(self, position_px: np.ndarray) -> np.ndarray:
        """Eq. (3): h_i^ext = exp(-||c_i - G(t)||^2 / sigma^2) for one hand position G(t) (2,)."""
        d2 = np.sum((self.centres_px - position_px) ** 2, axis=-1)
        return np.exp(-d2 / self.config.sigma_px ** 2)

    def step(self, position_px: np.ndarray, learn: bool = True) -> np.ndarray:
        """Advance one frame with hand position G(t); return the spikes p(t) (N,)."""
        cfg = self.config
        p_prev = self.p
        # Synaptic term (brief): h^syn_i(t) = gamma_syn h_i(t-1) + sum_{j != i} w_ji p_j(t-1).
        h_syn = cfg.gamma_syn * self.h + p_prev @ self.weights
        # Refractory term (brief): h^ref_i(t) = gamma_ref h^ref_i(t-1) - R if i fired at t-1.
        self.h_ref = cfg.gamma_ref * self.h_ref - cfg.refractory_r * p_prev
        self.h = np.tanh(h_syn + self.external(position_px) + self.h_ref)  # eq. (1)
        self.p = (self.h >= cfg.threshold).astype(float)  # eq. (2), h_i(t) >= q_i
        if learn:
            # Eq. (4): w_ji <- tanh(gamma_wgt w_ji + xi_wgt p_i(t) p_j(t-1)), for j != i.
            self.weights = np.tanh(cfg.gamma_wgt * self.weights + cfg.xi_wgt * np.outer(p_prev, self.p))
            np.fill_diagonal(self.weights, 0.0)
        return self.p

    def run(self, path_px: np.ndarray, learn: bool = True) -> FsnnRun:
        """Feed a whole gesture (T, 2) from a reset state; return its spikes and potentials."""
        path_px = np.asarray(path_px, dtype=float)
        if path_px.ndim != 2 or path_px.shape[1] != 2 or not np.all(np.isfinite(path_px)):
            raise FsnnError(f"a hand path must be a finite array (T, 2) in pixels, got shape {path_px.shape}")
        self.reset()
        spikes = np.zeros((len(path_px), self.n))
        potential = np.zeros((len(path_px), self.n))
        for t, g in enumerate(path_px):
            spikes[t] = self.step(g, learn)
            potential[t] = self.h
        return FsnnRun(spikes=spikes, potential=potential)

    def run_views(self, paths_px: np.ndarray) -> np.ndarray:
        """Feed V versions of a gesture (V, T, 2) side by side from reset states, weights frozen; spikes (V, T, N).

        The same eq. (1)-(3) as ``step`` in a batch; the Hebbian weights (eq. 4) are read, not learned.
        """
        paths_px = np.asarray(paths_px, dtype=float)
        if paths_px.ndim != 3 or paths_px.shape[2] != 2 or not np.all(np.isfinite(paths_px)):
            raise FsnnError(f"hand paths must be a finite array (V, T, 2) in pixels, got shape {paths_px.shape}")
        cfg = self.config
        views, frames = paths_px.shape[:2]
        h, h_ref, p = (np.zeros((views, self.n)) for _ in range(3))
        spikes = np.zeros((views, frames, self.n))
        d2 = ((paths_px[:, :, None, 0] - self.centres_px[:, 0]) ** 2
              + (paths_px[:, :, None, 1] - self.centres_px[:, 1]) ** 2)
        h_ext = np.exp(-d2 / cfg.sigma_px ** 2)  # eq. (3), every view and step at once: (V, T, N)
        for t in range(frames):
            h_ref = cfg.gamma_ref * h_ref - cfg.refractory_r * p
            h = np.tanh(cfg.gamma_syn * h + p @ self.weights + h_ext[:, t] + h_ref)  # eq. (1)
            p = (h >= cfg.threshold).astype(float)  # eq. (2)
            spikes[:, t] = p
        return spikes

    def set_weights(self, weights: np.ndarray) -> None:
        """Load Hebbian weights (N, N), e.g. from the knowledge base."""
        weights = np.asarray(weights, dtype=float)
        if weights.shape != (self.n, self.n) or not np.all(np.isfinite(weights)):
            raise FsnnError(f"FSNN weights must be a finite ({self.n}, {self.n}) array, got {weights.shape}")
        self.weights = weights.copy()
