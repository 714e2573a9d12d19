"""The map that clusters gesture encodings (the paper's SOM), learning online with a novelty test.

Each node holds one gesture class. A gesture whose quantisation error (distance to the best
used node) exceeds the novelty threshold is new and takes a free node; a known one moves its
node towards it. There is no neighbourhood: nodes are taken in the order gestures arrive, so
map neighbours are not similar gestures, and a neighbourhood wide enough to move a neighbour
merged classes (docs/learning.md, SOM, measured); the map is competitive learning with novelty.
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
        self.weights[m.node] += rate * (x - self.weights[m.node])
        self.hits[m.node] += 1
        return m

    def set_state(self, weights: np.ndarray, hits: np.ndarray) -> None:
        """Load weights (nodes, dim) and hit counts (nodes,), e.g. from the knowledge base."""
        weights = np.asarray(weights, dtype=float)
        hits = np.asarray(hits, dtype=int)
        if weights.shape != self.weights.shape or hits.shape != self.hits.shape or not np.all(np.isfinite(weights)):
            raise SomError(f"SOM state must be weights {self.weights.shape} and hits {self.hits.shape}, "
                           f"got {weights.shape} and {hits.shape}")
        self.weights, self.hits = weights.copy(), hits.copy()
