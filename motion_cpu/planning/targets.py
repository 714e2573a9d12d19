"""Map a hand path seen in the image to SSGA-2 target points for one arm (brief, section 2).

The path is resampled to m points evenly spaced along its length and mapped into a vertical
plane in front of the robot as a mirror image: what the camera sees at the image's left
(the person's right) lands on the robot's left (+y); image up is +z.
"""
from __future__ import annotations

import numpy as np

from common.config.learning import Ssga2Config
from common.errors import HubotError
from motion_cpu.planning import kinematics


class TargetError(HubotError):
    """A hand path cannot be turned into target points."""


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
    width, height = image_size
    pts = resample(path_uv, m)
    scale_m_px = 2.0 * config.target_half_size_m / max(width, height)
    center = plane_center_m(arm, config)
    du = pts[:, 0] - width / 2.0
    dv = pts[:, 1] - height / 2.0
    # Mirror image: image left (u small) is the robot's left (+y); image up (v small) is +z.
    return np.stack([np.full(m, center[0]), center[1] - du * scale_m_px, center[2] - dv * scale_m_px], axis=-1)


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
