"""SSGA-1: steady-state GA template matching that finds the glove centre G(t) (paper section 2.1).

An individual is a square template (u, v, r): centre in pixels and half-side. Its fitness is
the glove-mask fill inside the square minus the fill of the ring around it (half-side 1.6 r),
both O(1) from the mask's integral image, so a whole batch of children is scored in a few
numpy operations. Each step replaces the worst individuals by children of the elite (elite
crossover) mutated with a step that grows as the parent's fitness falls (adaptive mutation).
The population is carried from frame to frame, re-scored on the new frame first.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from common.config.perception import Ssga1Config

RING = 1.6  # outer half-side / inner half-side of the template
#: A mutation moves the centre by sigma pixels and the half-side by a third as much.
MUTATION_AXES = np.array([1.0, 1.0, 0.35])


@dataclass
class Match:
    """The best template of a frame: centre (u, v) refined to the mask centroid, half-side r, score."""

    u: float
    v: float
    r: float
    score: float
    pixels: int
    evaluations: int


#: A template's eight box edges from its (u, v, r): inner x0 y0 x1 y1, then the ring's outer x0 y0 x1 y1.
_EDGE_CENTRE = [0, 1, 0, 1, 0, 1, 0, 1]
_EDGE_HALF = np.array([-1.0, -1.0, 1.0, 1.0, -RING, -RING, RING, RING])


def template_fitness(ii: np.ndarray, pop: np.ndarray) -> np.ndarray:
    """Fill inside minus fill of the ring, for every row (u, v, r) of ``pop``; ``ii`` is the integral image."""
    h, w = ii.shape[0] - 1, ii.shape[1] - 1
    raw = np.rint(pop[:, _EDGE_CENTRE] + pop[:, 2:3] * _EDGE_HALF)        # (n, 8)
    edge = np.clip(raw, 0, (w, h, w, h, w, h, w, h)).astype(np.intp)
    x0, y0, x1, y1 = edge[:, [0, 4]], edge[:, [1, 5]], edge[:, [2, 6]], edge[:, [3, 7]]  # (n, 2): inner, outer
    flat, stride = ii.ravel(), w + 1
    row0, row1 = y0 * stride, y1 * stride
    sums = (flat[row1 + x1] - flat[row0 + x1] - flat[row1 + x0] + flat[row0 + x0]).astype(np.float64)
    areas = ((x1 - x0) * (y1 - y0)).astype(np.float64)
    # The inner area is taken unclipped, so a glove cut by the image edge scores less.
    a_in = np.maximum(raw[:, 2] - raw[:, 0], 1.0) * np.maximum(raw[:, 3] - raw[:, 1], 1.0)
    ring_area = np.maximum(areas[:, 1] - areas[:, 0], 1.0)
    return sums[:, 0] / a_in - (sums[:, 1] - sums[:, 0]) / ring_area


class Ssga1:
    """The glove tracker's GA; ``search(mask, ii, region)`` returns the best Match or None."""

    def __init__(self, cfg: Ssga1Config, r_min_px: float, r_max_px: float) -> None:
        self.cfg = cfg
        self.r_min, self.r_max = float(r_min_px), float(r_max_px)
        self.rng = np.random.default_rng(cfg.seed)
        self.pop: np.ndarray | None = None
        self.fit: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the population (the glove was lost): the next frame starts from the colour mask."""
        self.pop = None

    def _clamp(self, pop: np.ndarray, region: tuple[int, int, int, int]) -> np.ndarray:
        x0, y0, x1, y1 = region
        return np.clip(pop, (x0, y0, self.r_min), (x1, y1, self.r_max), out=pop)

    def _immigrants(self, n: int, mask: np.ndarray, region: tuple[int, int, int, int],
                    seeds: np.ndarray) -> np.ndarray:
        """``n`` templates centred on random glove-coloured pixels of the region (uniform if none)."""
        out = np.empty((n, 3))
        x0, y0, x1, y1 = region
        if len(seeds):
            pick = seeds[self.rng.integers(0, len(seeds), n)]
            rw = x1 - x0
            out[:, 0] = x0 + pick % rw + 0.5
            out[:, 1] = y0 + pick // rw + 0.5
        else:
            out[:, 0] = self.rng.uniform(x0, x1, n)
            out[:, 1] = self.rng.uniform(y0, y1, n)
        out[:, 2] = self.rng.uniform(self.r_min, self.r_max, n)
        return out

    def search(self, mask: np.ndarray, ii: np.ndarray, region: tuple[int, int, int, int],
               refine_scale: float = 1.3) -> Match | None:
        """Run one frame's budget of evaluations inside ``region`` = (x0, y0, x1, y1) pixels.

        The best template's centre is refined to the mask centroid in a window ``refine_scale`` x r (+1 px).
        """
        x0, y0, x1, y1 = region
        seeds = np.flatnonzero(mask[y0:y1, x0:x1])
        if len(seeds) == 0:
            self.reset()
            return None
        cfg, rng = self.cfg, self.rng
        n_pop = cfg.population
        if self.pop is None:
            self.pop = self._immigrants(n_pop, mask, region, seeds)
        pop = self._clamp(self.pop, region)
        fit = template_fitness(ii, pop)
        evals = n_pop
        # The frame's randomness drawn at once (a few numpy calls, not a few per step).
        steps = -(-max(cfg.evaluations_per_frame - n_pop, 0) // cfg.batch)
        partners_all = rng.integers(0, n_pop, (steps, cfg.batch))
        take_all = rng.random((steps, cfg.batch, 3)) < 0.5
        noise_all = rng.standard_normal((steps, cfg.batch, 3)) * MUTATION_AXES
        n_imm_full = int(round(cfg.immigrants * cfg.batch))
        immigrants = self._immigrants(steps * n_imm_full, mask, region, seeds) if n_imm_full else None
        for step in range(steps):
            n = min(cfg.batch, cfg.evaluations_per_frame - evals)
            elite = int(np.argmax(fit))
            partners = partners_all[step, :n]
            # Elite crossover: each gene from the elite or the partner.
            child = np.where(take_all[step, :n], pop[elite], pop[partners])
            # Adaptive mutation: a worse parent mutates further (sigma in pixels; r moves a third as much).
            span = max(fit[elite] - fit.min(), 1e-9)
            sigma = cfg.sigma_min_px + cfg.sigma_scale_px * (fit[elite] - fit[partners]) / span
            child += noise_all[step, :n] * sigma[:, None]
            n_imm = int(round(cfg.immigrants * n))
            if n_imm:
                child[:n_imm] = immigrants[step * n_imm_full:step * n_imm_full + n_imm]
            child = self._clamp(child, region)
            child_fit = template_fitness(ii, child)
            evals += n
            # Steady-state replacement: the worst n of parents+children leave.
            all_pop = np.concatenate([pop, child])
            all_fit = np.concatenate([fit, child_fit])
            keep = np.argpartition(-all_fit, n_pop - 1)[:n_pop]
            pop, fit = all_pop[keep], all_fit[keep]
        self.pop, self.fit = pop, fit
        best = int(np.argmax(fit))
        u, v, r = pop[best]
        return self._refine(mask, float(u), float(v), float(r), float(fit[best]), evals, refine_scale)

    @staticmethod
    def _refine(mask: np.ndarray, u: float, v: float, r: float, score: float, evals: int,
                scale: float = 1.3) -> Match:
        """Sub-pixel centre: the centroid of the glove pixels in a window a little larger than the template."""
        h, w = mask.shape
        half = scale * r + 1.0
        x0, x1 = max(int(u - half), 0), min(int(np.ceil(u + half)), w)
        y0, y1 = max(int(v - half), 0), min(int(np.ceil(v + half)), h)
        m = cv2.moments(mask[y0:y1, x0:x1], binaryImage=True)
        if m["m00"] <= 0:
            return Match(u, v, r, score, 0, evals)
        return Match(x0 + m["m10"] / m["m00"] + 0.5, y0 + m["m01"] / m["m00"] + 0.5, r, score, int(m["m00"]), evals)
