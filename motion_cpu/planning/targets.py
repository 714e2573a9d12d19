"""Map a hand path seen in the image to SSGA-2 target points for one arm (brief, section 2).

The path is resampled to m points evenly spaced along its length and mapped into a vertical
plane in front of the robot as a mirror image: what the camera sees at the image's left
(the person's right) lands on the robot's left (+y); image up is +z. By default each gesture
is centred in the arm's reachable region in that plane and sized against it (``plane_map``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.config.learning import Ssga2Config
from common.errors import HubotError
from motion_cpu.planning import kinematics


class TargetError(HubotError):
    """A hand path cannot be turned into target points."""


def smooth_path(path_px: np.ndarray, frames: int) -> np.ndarray:
    """Centred moving average over ``frames`` frames (ends held), so tracker jitter adds neither arc length
    (the encoding) nor acceleration (the plan)."""
    path_px = np.asarray(path_px, dtype=float)
    if path_px.ndim != 2 or path_px.shape[1] != 2 or len(path_px) < 2 or not np.all(np.isfinite(path_px)):
        raise TargetError(f"a hand path must be a finite array (T >= 2, 2) in pixels, got shape {path_px.shape}")
    if frames <= 1:
        return path_px
    half = frames // 2
    padded = np.pad(path_px, ((half, frames - 1 - half), (0, 0)), mode="edge")
    kernel = np.ones(frames) / frames
    return np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(2)], axis=-1)


def resample(path: np.ndarray, m: int) -> np.ndarray:
    """``m`` points evenly spaced by arc length along a polyline ``path`` (n, d)."""
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or len(path) < 1 or not np.all(np.isfinite(path)):
        raise TargetError(f"a path must be a finite array (n, d) with n >= 1, got shape {path.shape}")
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] <= 0.0:
        return np.repeat(path[:1], m, axis=0)
    s = np.linspace(0.0, cum[-1], m)
    return np.stack([np.interp(s, cum, path[:, d]) for d in range(path.shape[1])], axis=-1)


def plane_center_m(arm: str, config: Ssga2Config = Ssga2Config()) -> np.ndarray:
    """Centre (3,) of the target region: in front of the arm's shoulder, offset outward."""
    shoulder = kinematics.chain(arm).base_position_m
    outward = -1.0 if arm == "right" else 1.0  # the right arm's outside is -y
    return np.array([config.target_plane_x_m, shoulder[1] + outward * config.target_center_out_m,
                     config.target_center_z_m])


def image_path_to_targets(path_uv: np.ndarray, arm: str, m: int | None = None, *,
                          image_size: tuple[int, int] = (160, 120),
                          config: Ssga2Config = Ssga2Config()) -> np.ndarray:
    """Targets (m, 3) in metres, base frame, for a hand path (n, 2) in image pixels (u right, v down)."""
    m = config.intermediate_points if m is None else m
    return map_to_plane(resample(path_uv, m), arm, image_size=image_size, config=config, path_uv=path_uv)


@dataclass(frozen=True)
class PlaneMap:
    """Image pixels -> the arm's target plane, as a mirror image: target = centre + scale * (-(u - u0), -(v - v0))."""

    arm: str
    scale_m_px: float
    centre_px: tuple[float, float]   # (u0, v0): the image point that lands on centre_m
    centre_m: np.ndarray             # (3,) in the base frame
    #: The gesture was scaled down to fit the reachable region (``target_mapping = "reach"``).
    fitted: bool = False

    def __call__(self, pts: np.ndarray) -> np.ndarray:
        """Image points (m, 2) in pixels -> targets (m, 3) in metres, base frame."""
        pts = np.asarray(pts, dtype=float)
        du = pts[:, 0] - self.centre_px[0]
        dv = pts[:, 1] - self.centre_px[1]
        # Mirror image: image left (u small) is the robot's left (+y); image up (v small) is +z.
        c = self.centre_m
        return np.stack([np.full(len(pts), c[0]), c[1] - du * self.scale_m_px, c[2] - dv * self.scale_m_px], axis=-1)


def plane_map(path_uv: np.ndarray, arm: str, *, image_size: tuple[int, int] = (160, 120),
              config: Ssga2Config = Ssga2Config()) -> PlaneMap:
    """How a hand path (n, 2) in pixels maps into the arm's plane (``Ssga2Config.target_mapping``).

    "reach": the path's box centre goes where the path, at ``reach_gain`` times the scale that fits
    the whole image into the arm's reachable region (``reach_margin_m`` inside it), or at
    ``min_size_cm`` across if that is larger, lies deepest in the region; a path that would leave it
    is scaled down until it fits. "square": the image onto
    a fixed square of half-size ``target_half_size_m`` around :func:`plane_center_m`.
    """
    width, height = image_size
    centre = plane_center_m(arm, config)
    if config.target_mapping == "square":
        return PlaneMap(arm, 2.0 * config.target_half_size_m / max(width, height), (width / 2.0, height / 2.0), centre)
    from motion_cpu.planning import reach
    path = np.asarray(path_uv, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) < 1 or not np.all(np.isfinite(path)):
        raise TargetError(f"a hand path must be a finite array (n, 2), got shape {path.shape}")
    region = reach.region(arm, config.target_plane_x_m)
    y0, y1, z0, z1 = region.extent_m(config.reach_margin_m)
    nominal = config.reach_gain * min((y1 - y0) / width, (z1 - z0) / height)
    # Never smaller than the size floor: how big a gesture looks in the image depends on how far away the
    # person stands, not on the gesture; the robot draws every one at least min_size_cm across.
    extent_px = float(np.max(np.ptp(path, axis=0)))
    if extent_px > 0.0:
        nominal = max(nominal, config.min_size_cm / 100.0 / extent_px)
    # The path as the robot draws it, in (y, z) per pixel: mirrored left-right, image up is +z.
    shape = np.stack([-path[:, 0], -path[:, 1]], axis=-1)
    placed = reach.fit(region, shape, nominal, config.reach_margin_m, centre[1:])
    box_centre = (path.max(axis=0) + path.min(axis=0)) / 2.0
    return PlaneMap(arm, placed.scale, (float(box_centre[0]), float(box_centre[1])),
                    np.array([config.target_plane_x_m, placed.centre_m[0], placed.centre_m[1]]), placed.fitted)


def map_to_plane(pts: np.ndarray, arm: str, *, image_size: tuple[int, int] = (160, 120),
                 config: Ssga2Config = Ssga2Config(), path_uv: np.ndarray | None = None) -> np.ndarray:
    """Image points (m, 2) in pixels -> targets (m, 3) in the arm's vertical plane, as a mirror image.

    The map is fitted to ``path_uv`` (the whole hand path the points come from) when given, else to the points.
    """
    return plane_map(pts if path_uv is None else path_uv, arm, image_size=image_size, config=config)(pts)


def reachable_path(arm: str, m: int, rng: np.random.Generator, *, amplitude_rad: float = 0.35) -> tuple[np.ndarray, np.ndarray]:
    """A smooth random joint trajectory (m, 4) with the hand in front of the body, and its FK targets (m, 3).

    An exact solution exists by construction: for benchmarks and tests of the planner.
    """
    from common.joints import arm_limits

    lo, hi = arm_limits(arm)
    # Middle configuration: arm raised forward, some roll, any yaw, elbow bent.
    mid = rng.uniform([0.8, 0.0, -0.8, 0.3], [2.0, 1.0, 0.8, 1.8])
    s = np.linspace(0.0, 1.0, m)[:, None]
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(2, 4))
    amp = rng.uniform(0.3, 1.0, size=(2, 4)) * amplitude_rad
    traj = mid + amp[0] * np.sin(2.0 * np.pi * s + phase[0]) + 0.5 * amp[1] * np.sin(4.0 * np.pi * s + phase[1])
    traj = np.clip(traj, lo, hi)
    return traj, kinematics.forward(arm, traj)


def _douglas_peucker(path: np.ndarray, tolerance: float) -> list[int]:
    """Indices of the vertices a polyline keeps within ``tolerance`` (its turning points and stroke ends)."""
    keep = {0, len(path) - 1}
    stack = [(0, len(path) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        seg = path[b] - path[a]
        rel = path[a + 1:b] - path[a]
        # Distance to the chord as a segment, not as a line: a stroke out and back (an up-down, a
        # wave) has its ends close together, and the line through them can run along the stroke.
        length2 = float(seg @ seg)
        along = np.clip(rel @ seg / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(rel))
        dist = np.linalg.norm(rel - along[:, None] * seg, axis=1)
        i = int(np.argmax(dist))
        if dist[i] > tolerance:
            keep.add(a + 1 + i)
            stack += [(a, a + 1 + i), (a + 1 + i, b)]
    return sorted(keep)


def gesture_points(path_uv: np.ndarray, timestamps_s: np.ndarray, config: Ssga2Config = Ssga2Config()
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Points (m, 2) along a hand path and the times (m,) the hand passed them, m chosen by the path.

    Kept: the turning points and stroke ends (Douglas-Peucker within ``shape_tolerance`` of the
    path's extent) and where the hand comes to rest or sets off. Every gap longer than
    1/(``intermediate_points`` - 1) of the path's length or duration is then split evenly, so
    both the shape and the speed profile are carried; m stays within [``intermediate_points``,
    ``max_points``] (the tolerance relaxes).
    Times are seconds from the gesture's start: the first is 0.0, the last its duration.
    """
    path = np.asarray(path_uv, dtype=float)
    t = np.asarray(timestamps_s, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) < 2 or not np.all(np.isfinite(path)):
        raise TargetError(f"a hand path must be a finite array (n >= 2, 2), got shape {path.shape}")
    if t.shape != (len(path),) or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise TargetError("timestamps_s must be one strictly increasing finite time per path sample")
    t = t - t[0]
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    extent = float(np.linalg.norm(path.max(axis=0) - path.min(axis=0)))
    m_min, m_max = config.intermediate_points, config.max_points
    tolerance = config.shape_tolerance * max(extent, 1e-9)
    # Where the hand comes to rest and where it sets off again: the robot pauses there too.
    step = np.diff(cum)
    resting = step < 0.05 * max(float(np.median(step)), 1e-12)
    change = np.flatnonzero(np.diff(resting.astype(int)))
    stops = {int(i) + 1 for i in change}
    while True:
        # Positions along the sample index (a continuous parameter), so times interpolate exactly.
        params = [float(i) for i in sorted(set(_douglas_peucker(path, tolerance)) | stops)]
        length_step = cum[-1] / (m_min - 1)
        time_step = t[-1] / (m_min - 1)
        idx = np.arange(len(path), dtype=float)
        measure = cum / max(length_step, 1e-12) + t / time_step
        out = [params[0]]
        for a, b in zip(params[:-1], params[1:]):
            gap_len = np.interp(b, idx, cum) - np.interp(a, idx, cum)
            gap_t = np.interp(b, idx, t) - np.interp(a, idx, t)
            pieces = int(np.ceil(max(gap_len / max(length_step, 1e-12), gap_t / time_step) - 1e-9))
            if pieces > 1:
                # Split evenly in length + time (strictly increasing): by arc length where the hand
                # moved, by time where it dwelt.
                lo, hi = int(a), int(b) + 1
                even = np.linspace(np.interp(a, idx, measure), np.interp(b, idx, measure), pieces + 1)[1:-1]
                inner = np.interp(even, measure[lo:hi], idx[lo:hi])
                out += inner.tolist()
            out.append(b)
        if len(out) <= m_max or tolerance > extent:
            break
        tolerance *= 1.5
    u = np.asarray(out)
    if len(u) > m_max:
        u = np.interp(np.linspace(0, len(u) - 1, m_max), np.arange(len(u)), u)
    elif len(u) < m_min:
        u = np.interp(np.linspace(0, len(u) - 1, m_min), np.arange(len(u)), u)
    u = np.unique(u)  # strictly increasing sample positions
    pts = np.stack([np.interp(u, idx, path[:, 0]), np.interp(u, idx, path[:, 1])], axis=-1)
    return pts, np.interp(u, idx, t)


def gesture_targets(path_uv: np.ndarray, timestamps_s: np.ndarray, arm: str, *,
                    image_size: tuple[int, int] = (160, 120),
                    config: Ssga2Config = Ssga2Config()) -> tuple[np.ndarray, np.ndarray]:
    """Targets (m, 3) in metres and their times (m,) in s for a demonstrated gesture (see gesture_points), from
    the hand path smoothed over ``config.smooth_frames``."""
    path = smooth_path(path_uv, config.smooth_frames)
    pts, times_s = gesture_points(path, timestamps_s, config)
    return map_to_plane(pts, arm, image_size=image_size, config=config, path_uv=path), times_s
