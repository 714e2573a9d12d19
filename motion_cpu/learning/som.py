"""The self-organising map that clusters gesture encodings (the paper's 10-node SOM).

Nodes lie on a line (node index is the map coordinate). Competitive learning moves the
best-matching node and, less, its map neighbours towards each input; the neighbourhood and
the rate shrink during batch training. A gesture whose quantisation error (distance to the
best node) exceeds the novelty threshold is new: online learning gives it a free node.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.config.learning import SomConfig
from common.errors import HubotError


class SomError(HubotError):
    """Bad input to the SOM (dimension, non-finite values, weights of the wrong shape)."""


@dataclass(frozen=True)
class Match:
    """Where one gesture falls on the map."""

    node: int
    quantisation_error: float
    is_new: bool  # farther than the novelty threshold from every used node


class Som:
    """Weights (nodes, dim), which nodes hold a gesture, and how often each was selected."""

    def __init__(self, dim: int, config: SomConfig = SomConfig(), seed: int = 0):
        self.config = config
        self.dim = dim
        rng = np.random.default_rng(seed)
        w = rng.standard_normal((config.nodes, dim))
        self.weights = w / np.linalg.norm(w, axis=1, keepdims=True)
        self.hits = np.zeros(config.nodes, dtype=int)

    def _check(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape[-1:] != (self.dim,) or not np.all(np.isfinite(x)):
            raise SomError(f"SOM input must be finite with last dimension {self.dim}, got shape {x.shape}")
        return x

    def used(self) -> np.ndarray:
        """Boolean mask of nodes that hold a gesture (selected at least once)."""
        return self.hits > 0

    def match(self, x: np.ndarray) -> Match:
        """Best-matching used node (any node while none is used) and its quantisation error."""
        x = self._check(x)
        d = np.linalg.norm(self.weights - x, axis=1)
        used = self.used()
        pool = np.flatnonzero(used) if used.any() else np.arange(len(d))
        node = int(pool[np.argmin(d[pool])])
        qe = float(d[node])
        return Match(node=node, quantisation_error=qe, is_new=(not used.any()) or qe > self.config.novelty_threshold)

    def _neighbourhood(self, winner: int, radius: float) -> np.ndarray:
        """Gaussian neighbourhood over the node line, 1 at the winner."""
        idx = np.arange(len(self.weights))
        if radius <= 0:
            return (idx == winner).astype(float)
        return np.exp(-((idx - winner) ** 2) / (2.0 * radius ** 2))

    def learn(self, x: np.ndarray) -> Match:
        """One online trial: a new gesture takes a free node (or the least used one), a known one is refined."""
        x = self._check(x)
        m = self.match(x)
        if m.is_new:
            free = np.flatnonzero(~self.used())
            node = int(free[0]) if len(free) else int(np.argmin(self.hits))
            self.weights[node] = x
            self.hits[node] = 1
            return Match(node=node, quantisation_error=m.quantisation_error, is_new=True)
        # The winner's rate is 1 / (its gestures + 1), never below online_rate: the node is the
        # mean of its first repetitions, not the first one, then follows slow drift.
        rate = max(self.config.online_rate, 1.0 / (self.hits[m.node] + 1))
        h = self._neighbourhood(m.node, self.config.radius_end) * self.used()
        self.weights += rate * h[:, None] * (x - self.weights)
        self.hits[m.node] += 1
        return m

    def train(self, data: np.ndarray, rng: np.random.Generator, epochs: int | None = None) -> None:
        """Batch competitive learning with a linearly shrinking rate and neighbourhood radius."""
        data = self._check(data)
        cfg = self.config
        epochs = cfg.epochs if epochs is None else epochs
        for e in range(epochs):
            frac = e / max(1, epochs - 1)
            rate = cfg.learning_rate + (cfg.learning_rate_end - cfg.learning_rate) * frac
            radius = cfg.radius + (cfg.radius_end - cfg.radius) * frac
            for x in data[rng.permutation(len(data))]:
                winner = int(np.argmin(np.linalg.norm(self.weights - x, axis=1)))
                self.weights += rate * self._neighbourhood(winner, radius)[:, None] * (x - self.weights)
        winners = np.argmin(np.linalg.norm(self.weights[None] - data[:, None], axis=2), axis=1)
        self.hits = np.bincount(winners, minlength=len(self.weights))

    def fit(self, data: np.ndarray, rng: np.random.Generator, epochs: int | None = None) -> None:
        """Online novelty pass over ``data`` (seeds one node per distinct gesture), then refinement.

        Refinement is competitive learning among the used nodes only, with the final (small)
        neighbourhood, so free nodes stay free for gestures not yet seen.
        """
        data = self._check(data)
        for x in data[rng.permutation(len(data))]:
            self.learn(x)
        cfg = self.config
        epochs = cfg.epochs if epochs is None else epochs
        for e in range(epochs):
            rate = cfg.learning_rate_end + (cfg.online_rate - cfg.learning_rate_end) * (1 - e / max(1, epochs - 1))
            for x in data[rng.permutation(len(data))]:
                m = self.match(x)
                h = self._neighbourhood(m.node, cfg.radius_end) * self.used()
                self.weights += rate * h[:, None] * (x - self.weights)

    def set_state(self, weights: np.ndarray, hits: np.ndarray) -> None:
        """Load weights (nodes, dim) and hit counts (nodes,), e.g. from the knowledge base."""
        weights = np.asarray(weights, dtype=float)
        hits = np.asarray(hits, dtype=int)
        if weights.shape != self.weights.shape or hits.shape != self.hits.shape or not np.all(np.isfinite(weights)):
            raise SomError(f"SOM state must be weights {self.weights.shape} and hits {self.hits.shape}, "
                           f"got {weights.shape} and {hits.shape}")
        self.weights, self.hits = weights.copy(), hits.copy()
