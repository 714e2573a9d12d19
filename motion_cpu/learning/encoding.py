"""From one gesture to the fixed-length unit vector the SOM clusters.

Additions to the paper (docs/learning.md): the hand path is smoothed over a few frames and
resampled evenly by arc length (spike counts follow where the hand went, not how long it
dwelt there), centred and scaled; 16 views shifted by fractions of a grid cell are averaged
(a 2 px shift no longer decides whether a neuron fires); the spikes are read without regard
to where along a closed shape the person started: per-neuron counts (where the hand went)
plus the net direction of transitions read from a decaying spike trace (in what order, so
clockwise and counter-clockwise differ).
"""
from __future__ import annotations

import numpy as np

from common.config.learning import FsnnConfig
from motion_cpu.learning.fsnn import Fsnn, FsnnError
from motion_cpu.planning.targets import smooth_path

__all__ = ["smooth_path"]  # the hand path's smoothing, shared with the planning (re-exported)


def _check_path(path_px: np.ndarray) -> np.ndarray:
    path_px = np.asarray(path_px, dtype=float)
    if path_px.ndim != 2 or path_px.shape[1] != 2 or len(path_px) < 2 or not np.all(np.isfinite(path_px)):
        raise FsnnError(f"a hand path must be a finite array (T >= 2, 2) in pixels, got shape {path_px.shape}")
    return path_px


def resample_by_arc_length(path_px: np.ndarray, points: int) -> np.ndarray:
    """``points`` positions evenly spaced along the path (its ends kept): the hand's speed profile drops out."""
    path_px = _check_path(path_px)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path_px, axis=0), axis=1))])
    if cum[-1] <= 0.0:
        return np.repeat(path_px[:1], points, axis=0)
    s = np.linspace(0.0, cum[-1], points)
    return np.stack([np.interp(s, cum, path_px[:, 0]), np.interp(s, cum, path_px[:, 1])], axis=-1)


def normalise_path(path_px: np.ndarray, image_size: tuple[int, int] = (160, 120),
                   extent: float = FsnnConfig.normalise_extent) -> np.ndarray:
    """Centre a path (T, 2) on the image and scale it so its largest excursion is ``extent`` x image height."""
    path_px = _check_path(path_px)
    centred = path_px - path_px.mean(axis=0)
    reach = np.max(np.abs(centred))
    scale = extent * image_size[1] / reach if reach > 0 else 1.0
    return centred * scale + np.array(image_size, dtype=float) / 2.0


def transition_flow(spikes: np.ndarray, decay: float) -> np.ndarray:
    """Net transitions (..., N, N), antisymmetric: F[j, i] > 0 when i tends to fire after j.

    A trace e_j(t) = decay e_j(t-1) + p_j(t-1) remembers recent spikes; each spike of i adds
    e_j(t) to T[j, i] for every j != i; F = T - T^T keeps only the direction. ``spikes`` is
    (T, N) or a batch of views (V, T, N).
    """
    spikes = np.asarray(spikes, dtype=float)
    batch = spikes[None] if spikes.ndim == 2 else spikes
    n = batch.shape[2]
    traces = np.zeros_like(batch)  # e(t) for every step, then all the T[j, i] sums in one product
    for t in range(1, batch.shape[1]):
        traces[:, t] = decay * traces[:, t - 1] + batch[:, t - 1]
    counts = np.swapaxes(traces, 1, 2) @ batch  # (V, N, T) @ (V, T, N): T[j, i] = sum_t e_j(t) p_i(t)
    idx = np.arange(n)
    counts[:, idx, idx] = 0.0
    flow = counts - np.swapaxes(counts, 1, 2)
    return flow[0] if spikes.ndim == 2 else flow


def encode_spikes(spikes: np.ndarray, decay: float, flow_weight: float = FsnnConfig.flow_weight) -> np.ndarray:
    """Unit vector [counts (N), flow_weight x upper triangle of the net flow (N(N-1)/2)] / total spikes.

    For a batch of views (V, T, N) the views' unit vectors are averaged, then scaled to unit length.
    """
    spikes = np.asarray(spikes, dtype=float)
    batch = spikes[None] if spikes.ndim == 2 else spikes
    n = batch.shape[2]
    counts = batch.sum(axis=1)
    upper = np.triu_indices(n, k=1)
    flow = flow_weight * transition_flow(batch, decay)[:, upper[0], upper[1]]
    vec = np.concatenate([counts, flow], axis=1) / np.maximum(1.0, counts.sum(axis=1, keepdims=True))
    vec = vec / np.maximum(1e-12, np.linalg.norm(vec, axis=1, keepdims=True))
    vec = vec.mean(axis=0)
    norm = np.linalg.norm(vec)
    return vec / norm if norm > 0 else vec


def view_offsets_px(config: FsnnConfig, image_size: tuple[int, int] = (160, 120)) -> np.ndarray:
    """Sub-cell shifts (V, 2) of a gesture against the grid: ``views_per_axis``^2 of them within +-``view_span_cells``."""
    k = config.views_per_axis
    if k == 1:
        return np.zeros((1, 2))
    a = np.linspace(-config.view_span_cells, config.view_span_cells, k)
    cell = np.array(image_size, dtype=float) / config.grid
    return np.array([(x * cell[0], y * cell[1]) for x in a for y in a])


def encoding_length(grid: int) -> int:
    """Length of the encoding for a grid x grid network."""
    n = grid * grid
    return n + n * (n - 1) // 2


def prepare_path(path_px: np.ndarray, config: FsnnConfig, image_size: tuple[int, int] = (160, 120)) -> np.ndarray:
    """What the FSNN is fed for one gesture: smoothed, resampled by arc length, centred and scaled."""
    path = smooth_path(path_px, config.smooth_frames)
    if config.resample_points > 0:
        path = resample_by_arc_length(path, config.resample_points)
    return normalise_path(path, image_size, config.normalise_extent)


def encode_gesture(path_px: np.ndarray, fsnn: Fsnn, image_size: tuple[int, int] = (160, 120),
                   learn: bool = True) -> np.ndarray:
    """Prepare a gesture, run it through the FSNN (eq. 1-4, one resampled point per step) and encode the spikes.

    The encoding averages views of the gesture shifted by fractions of a grid cell (weights
    frozen), so where the path passes a neuron's centre does not decide whether it fires. With
    ``learn`` the network then learns its Hebbian weights (eq. 4) from the gesture as seen.
    """
    cfg = fsnn.config
    path = prepare_path(path_px, cfg, image_size)
    spikes = fsnn.run_views(path[None] + view_offsets_px(cfg, image_size)[:, None])
    if learn:
        fsnn.run(path, learn=True)
    return encode_spikes(spikes, cfg.trace_decay, cfg.flow_weight)
