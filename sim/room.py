"""The room the robot stands in: a box floor (much cheaper to render than plane.urdf), walls, clutter."""
from __future__ import annotations

import numpy as np
import pybullet as p


def body(client: int, shape: int, half: tuple[float, ...], pos, rgba, orn=(0, 0, 0, 1)) -> int:
    """A static visual-only body (no collision: nothing here touches the robot)."""
    kw = {"rgbaColor": list(rgba), "physicsClientId": client}
    if shape == p.GEOM_BOX:
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=list(half), **kw)
    elif shape == p.GEOM_SPHERE:
        vis = p.createVisualShape(p.GEOM_SPHERE, radius=half[0], **kw)
    else:
        vis = p.createVisualShape(p.GEOM_CYLINDER, radius=half[0], length=2 * half[1], **kw)
    return p.createMultiBody(baseMass=0, baseVisualShapeIndex=vis, baseCollisionShapeIndex=-1,
                             basePosition=list(pos), baseOrientation=list(orn), physicsClientId=client)


FLOOR = (0.62, 0.58, 0.52, 1)
WALL = (0.82, 0.80, 0.74, 1)
#: A blue like the glove's; on a stand to the robot's right, well away from where the person stands.
DISTRACTOR_POS = (3.0, -1.35, 1.0)
DISTRACTOR_RADIUS_M = 0.15


def build_room(client: int, *, clutter: bool, distractor: bool) -> dict[str, int]:
    """Floor, back and side walls, optional furniture and the optional blue distractor; returns the body ids."""
    ids = {
        "floor": body(client, p.GEOM_BOX, (5.0, 5.0, 0.01), (0, 0, -0.01), FLOOR),
        "back_wall": body(client, p.GEOM_BOX, (0.02, 3.0, 1.4), (3.8, 0, 1.4), WALL),
        "left_wall": body(client, p.GEOM_BOX, (4.0, 0.02, 1.4), (0, 3.0, 1.4), WALL),
        "right_wall": body(client, p.GEOM_BOX, (4.0, 0.02, 1.4), (0, -3.0, 1.4), WALL),
    }
    if clutter:
        ids["table"] = body(client, p.GEOM_BOX, (0.35, 0.5, 0.36), (2.6, 1.5, 0.36), (0.45, 0.30, 0.18, 1))
        ids["box_red"] = body(client, p.GEOM_BOX, (0.12, 0.12, 0.12), (2.6, 1.3, 0.84), (0.75, 0.15, 0.12, 1))
        ids["box_yellow"] = body(client, p.GEOM_BOX, (0.1, 0.15, 0.08), (2.6, 1.75, 0.80), (0.85, 0.75, 0.2, 1))
        ids["shelf"] = body(client, p.GEOM_BOX, (0.18, 0.45, 0.8), (3.55, -0.6, 0.8), (0.55, 0.45, 0.35, 1))
        ids["pot"] = body(client, p.GEOM_CYLINDER, (0.14, 0.2), (3.2, 2.2, 0.2), (0.5, 0.32, 0.2, 1))
        ids["plant"] = body(client, p.GEOM_SPHERE, (0.3,), (3.2, 2.2, 0.65), (0.2, 0.5, 0.2, 1))
        ids["poster"] = body(client, p.GEOM_BOX, (0.01, 0.35, 0.25), (3.77, 0.9, 1.6), (0.3, 0.55, 0.45, 1))
    if distractor:
        x, y, z = DISTRACTOR_POS
        ids["stand"] = body(client, p.GEOM_CYLINDER, (0.03, (z - DISTRACTOR_RADIUS_M) / 2),
                            (x, y, (z - DISTRACTOR_RADIUS_M) / 2), (0.3, 0.3, 0.3, 1))
        ids["distractor"] = body(client, p.GEOM_SPHERE, (DISTRACTOR_RADIUS_M,), DISTRACTOR_POS, (0.1, 0.2, 0.9, 1))
    return ids


def z_to(direction: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion turning the z axis onto ``direction`` (cylinders are built along z)."""
    d = np.asarray(direction, dtype=float)
    d = d / (np.linalg.norm(d) or 1.0)
    axis = np.cross([0.0, 0.0, 1.0], d)
    s = np.linalg.norm(axis)
    if s < 1e-9:
        return (0.0, 0.0, 0.0, 1.0) if d[2] > 0 else (1.0, 0.0, 0.0, 0.0)
    angle = np.arctan2(s, d[2])
    axis = axis / s * np.sin(angle / 2)
    return (float(axis[0]), float(axis[1]), float(axis[2]), float(np.cos(angle / 2)))


#: A second blue object of the glove's size and colour (sim/person.py GLOVE, GLOVE_RADIUS_M).
BLUE_OBJECT_RGBA = (0.10, 0.20, 0.90, 1)
BLUE_OBJECT_RADIUS_M = 0.05
#: A grey bar that passes between the camera and the glove plane.
PASSER_RGBA = (0.45, 0.45, 0.45, 1)
PASSER_HALF_M = (0.01, 0.02, 0.5)


def triangle(t_s: float, period_s: float) -> float:
    """A triangle wave in [-1, 1] with the given period (-1 at t = 0, rising)."""
    x = (t_s / period_s) % 1.0
    return 4 * x - 1 if x < 0.5 else 3 - 4 * x


def blue_object_position(t_s: float) -> tuple[float, float, float]:
    """A ball sweeping across the view just behind the glove plane, up and down over the person's chest.

    It leaves the image on both sides, crosses the person and passes close to the glove at times.
    """
    y = 0.75 * triangle(t_s + 1.2, 7.0)
    z = 0.95 + 0.28 * np.sin(2 * np.pi * t_s / 3.1)
    return (1.05, y, float(z))


def blue_follower_position(glove_trail_m: list[tuple[float, np.ndarray]], t_s: float) -> tuple[float, float, float]:
    """A ball that traces the glove's path 0.5 s behind it, 0.11 m to the glove's side and a little behind it
    (something blue the person holds in the other hand, say). It comes in from the image's side in the first
    2 s; it is apart from the glove where the gesture moves fast, and touches and merges with it in the image
    where the path comes back on itself and when the hand slows down or rests."""
    lag_s = 0.5
    past = [g for t, g in glove_trail_m if t <= t_s - lag_s]
    glove = past[-1] if past else glove_trail_m[0][1]
    beside = np.array([float(glove[0]) + 0.06, float(glove[1]) + 0.11, float(glove[2]) - 0.02])
    enter = min(1.0, max(0.0, t_s / 2.0))
    start = beside + [0.0, 0.9, 0.0]
    x, y, z = start + enter * (beside - start)
    return (float(x), float(y), float(z))


def passer_position(t_s: float) -> tuple[float, float, float]:
    """A bar sweeping sideways 0.65 m from the camera, crossing the glove's line of sight every ~1.7 s."""
    return (0.65, 0.05 + 0.32 * triangle(t_s, 3.4), 0.95)
