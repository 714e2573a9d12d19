"""From one gesture to the fixed-length unit vector the SOM clusters.

Two additions to the paper (design brief, section 5): the hand path is centred and scaled
before the FSNN sees it, and the FSNN's response is encoded without regard to where along a
closed shape the person started: per-neuron spike counts (where the hand went) plus the net
direction of transitions between neurons read from a decaying spike trace (in what order).
"""
from __future__ import annotations

import numpy as np

from common.config.learning import FsnnConfig
from motion_cpu.learning.fsnn import Fsnn, FsnnError


def normalise_path(path_px: np.ndarray, image_size: tuple[int, int] = (160, 120),
                   extent: float = FsnnConfig.normalise_extent) -> np.ndarray:
    """Centre a path (T, 2) on the image and scale it so its largest excursion is ``extent`` x image height."""
    path_px = np.asarray(path_px, dtype=float)
    if path_px.ndim != 2 or path_px.shape[1] != 2 or len(path_px) < 2 or not np.all(np.isfinite(path_px)):
        raise FsnnError(f"a hand path must be a finite array (T >= 2, 2) in pixels, got shape {path_px.shape}")
    centred = path_px - path_px.mean(axis=0)
    reach = np.max(np.abs(centred))
    scale = extent * image_size[1] / reach if reach > 0 else 1.0
    return centred * scale + np.array(image_size, dtype=float) / 2.0


def transition_flow(spikes: np.ndarray, decay: float) -> np.ndarray:
    """Net transitions (N, N), antisymmetric: F[j, i] > 0 when i tends to fire after j.

    A trace e_j(t) = decay e_j(t-1) + p_j(t-1) remembers recent spikes; each spike of i adds
    e_j(t) to T[j, i] for every j != i; F = T - T^T keeps only the direction.
    """
    n = spikes.shape[1]
    trace = np.zeros(n)
    counts = np.zeros((n, n))
    prev = np.zeros(n)
    for p in spikes:
        trace = decay * trace + prev
        if p.any():
            counts += np.outer(trace, p)
        prev = p
    np.fill_diagonal(counts, 0.0)
    return counts - counts.T


def encode_spikes(spikes: np.ndarray, decay: float, flow_weight: float = FsnnConfig.flow_weight) -> np.ndarray:
    """Unit vector [counts (N), flow_weight x upper triangle of the net flow (N(N-1)/2)] / total spikes."""
    n = spikes.shape[1]
    counts = spikes.sum(axis=0)
    flow = flow_weight * transition_flow(spikes, decay)[np.triu_indices(n, k=1)]
    vec = np.concatenate([counts, flow]) / max(1.0, counts.sum())
    norm = np.linalg.norm(vec)
    return vec / norm if norm > 0 else vec


def encoding_length(grid: int) -> int:
    """Length of the encoding for a grid x grid network."""
    n = grid * grid
    return n + n * (n - 1) // 2


def encode_gesture(path_px: np.ndarray, fsnn: Fsnn, image_size: tuple[int, int] = (160, 120),
                   learn: bool = True) -> np.ndarray:
    """Normalise a gesture, run it through the FSNN (eq. 1-4) and encode the spikes."""
    cfg = fsnn.config
    run = fsnn.run(normalise_path(path_px, image_size, cfg.normalise_extent), learn=learn)
    return encode_spikes(run.spikes, cfg.trace_decay, cfg.flow_weight)
