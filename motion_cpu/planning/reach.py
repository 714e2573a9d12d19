"""Where an arm's hand can go in the target plane, computed from the kinematics and the joint limits.

``region(arm, plane_x_m)`` is a grid over the vertical plane ``x = plane_x_m`` (the base frame's
y-z plane): a cell is reachable when damped least-squares IK (``local_search.restore``, from
several random starts within the joint limits) brings the hand within ``REACHED_M`` of it. The
right arm's hand reaches about 55 cm (lateral) by 62 cm (height) in the plane x = 0.22 m; the
left arm's region is its mirror image, computed the same way. ``fit(...)`` places a gesture in
that region: the largest scale up to a nominal one at which every point of it lies at least
``margin_m`` inside, and where (docs/learning.md, "Targets").
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from common.joints import arm_limits
from motion_cpu.planning import kinematics
from motion_cpu.planning.local_search import restore

#: Grid step of the region (m), IK starts per cell, IK iterations, and the residual that counts as reached (m).
GRID_M = 0.02
IK_STARTS = 4
IK_ITERATIONS = 30
REACHED_M = 1e-3
#: The grid spans this far from the shoulder (m): beyond any arm's reach.
SPAN_M = 0.8


@dataclass(frozen=True)
class Region:
    """The reachable cells of one arm in one plane: ``mask[i, j]`` for the point (ys[i], zs[j])."""

    arm: str
    plane_x_m: float
    ys: np.ndarray
    zs: np.ndarray
    mask: np.ndarray
    #: Distance (m) from each cell to the nearest unreachable one (0 outside).
    inside_m: np.ndarray

    @property
    def step_m(self) -> float:
        return float(self.ys[1] - self.ys[0])

    def extent_m(self, margin_m: float = 0.0) -> tuple[float, float, float, float]:
        """(y_min, y_max, z_min, z_max) of the cells at least ``margin_m`` inside."""
        ok = self.inside_m >= max(margin_m, 1e-12)
        if not ok.any():
            raise ValueError(f"no point of the {self.arm} arm's region lies {margin_m} m inside it")
        yy, zz = np.nonzero(ok)
        return float(self.ys[yy.min()]), float(self.ys[yy.max()]), float(self.zs[zz.min()]), float(self.zs[zz.max()])

    def inside(self, y: np.ndarray, z: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """Whether points (y, z) lie at least ``margin_m`` inside the region (nearest cell)."""
        i = np.rint((np.asarray(y) - self.ys[0]) / self.step_m).astype(int)
        j = np.rint((np.asarray(z) - self.zs[0]) / self.step_m).astype(int)
        ok = (i >= 0) & (i < len(self.ys)) & (j >= 0) & (j < len(self.zs))
        out = np.zeros(np.shape(i), dtype=bool)
        out[ok] = self.inside_m[i[ok], j[ok]] >= max(margin_m, 1e-12)
        return out


def plane_extent_m(points_m: np.ndarray) -> float:
    """How big a hand path (n, 3) is drawn: the larger side of its box in the target plane (y, z), in m."""
    return float(np.max(np.ptp(np.asarray(points_m, dtype=float)[:, 1:], axis=0)))


@functools.lru_cache(maxsize=8)
def region(arm: str, plane_x_m: float) -> Region:
    """The arm's reachable region in the plane ``x = plane_x_m`` (computed once per arm and plane, ~0.5 s)."""
    lo, hi = arm_limits(arm)
    shoulder = kinematics.chain(arm).base_position_m
    ys = np.arange(shoulder[1] - SPAN_M, shoulder[1] + SPAN_M + GRID_M / 2, GRID_M)
    zs = np.arange(max(0.0, shoulder[2] - SPAN_M), shoulder[2] + SPAN_M + GRID_M / 2, GRID_M)
    yy, zz = np.meshgrid(ys, zs, indexing="ij")
    targets = np.stack([np.full(yy.size, plane_x_m), yy.ravel(), zz.ravel()], axis=-1)
    best = np.full(len(targets), np.inf)
    rng = np.random.default_rng(0)  # the region is a fact of the arm: the same every time
    for _ in range(IK_STARTS):
        q = rng.uniform(lo, hi, size=(len(targets), 1, 4))
        for _ in range(IK_ITERATIONS):
            q = restore(arm, q, targets[:, None, :], lo, hi, damping=1e-4)
        best = np.minimum(best, np.linalg.norm(kinematics.forward(arm, q[:, 0]) - targets, axis=-1))
    mask = (best < REACHED_M).reshape(yy.shape)
    inside = ndimage.distance_transform_edt(mask) * GRID_M
    return Region(arm=arm, plane_x_m=float(plane_x_m), ys=ys, zs=zs, mask=mask, inside_m=inside)


@dataclass(frozen=True)
class Placement:
    """Where a gesture goes: plane point = centre_m + scale * (its own point - its centre), in (y, z)."""

    scale: float                 # m per unit of the gesture's own coordinates
    centre_m: np.ndarray         # (2,) y, z in the plane
    fitted: bool                 # the nominal scale did not fit and was reduced to the region


def fit(region_: Region, shape_yz: np.ndarray, nominal_scale: float, margin_m: float,
        preferred_m: np.ndarray) -> Placement:
    """The largest scale <= ``nominal_scale`` at which the gesture ``shape_yz`` (n, 2), centred on its box,
    lies ``margin_m`` inside the region everywhere, and the most interior centre at that scale (nearest
    ``preferred_m`` (2,) among equals)."""
    pts = np.asarray(shape_yz, dtype=float)
    rel = pts - (pts.max(axis=0) + pts.min(axis=0)) / 2.0
    ok = region_.inside_m >= max(margin_m, 1e-12)
    step = region_.step_m
    grid_y, grid_z = np.meshgrid(region_.ys, region_.zs, indexing="ij")

    def centres(scale: float) -> np.ndarray:
        """Cells where the gesture, centred there at ``scale``, lies on allowed cells throughout."""
        cells = np.unique(np.rint(rel * scale / step).astype(int), axis=0)
        feasible = ok.copy()
        for di, dj in cells:
            shifted = np.zeros_like(ok)
            src = ok[max(di, 0):ok.shape[0] + min(di, 0), max(dj, 0):ok.shape[1] + min(dj, 0)]
            shifted[max(-di, 0):ok.shape[0] + min(-di, 0), max(-dj, 0):ok.shape[1] + min(-dj, 0)] = src
            feasible &= shifted
        return feasible

    scale, fitted = float(nominal_scale), False
    feasible = centres(scale)
    if not feasible.any():
        fitted = True
        low, high = 0.0, scale
        for _ in range(14):  # bisection on the scale, to a 1e-4 share of the nominal one
            mid = (low + high) / 2.0
            if centres(mid).any():
                low = mid
            else:
                high = mid
        scale = low
        feasible = centres(scale)
        if not feasible.any():  # no point lies margin_m inside: the region's most interior point
            feasible = region_.inside_m == region_.inside_m.max()
    depth = ndimage.distance_transform_edt(feasible)
    pref = np.asarray(preferred_m, dtype=float)
    dist_pref = np.hypot(grid_y - pref[0], grid_z - pref[1])
    # The most interior feasible centre (to a grid step), nearest the preferred centre among those.
    candidates = feasible & (depth >= depth.max() - 1.0)
    k = np.argmin(np.where(candidates, dist_pref, np.inf))
    i, j = np.unravel_index(k, feasible.shape)
    return Placement(scale=scale, centre_m=np.array([region_.ys[i], region_.zs[j]]), fitted=fitted)
