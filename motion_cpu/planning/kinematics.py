"""Forward kinematics of Hubot's 4-DOF arms, read from the URDF (the one source of geometry).

``forward(arm, q)`` maps joint angles (..., 4) in rad to palm-centre positions (..., 3) in
metres in the base frame (x forward, y left, z up, origin on the floor).
"""
from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from common.errors import HubotError
from common.joints import ARM_JOINTS, END_EFFECTOR_LINK

URDF_PATH = Path(__file__).resolve().parents[2] / "sim" / "urdf" / "hubot.urdf"


class KinematicsError(HubotError):
    """The URDF does not describe the arm chain the joint table names, or a bad argument."""


@dataclass(frozen=True)
class Chain:
    """A serial chain: a fixed transform before each revolute joint, its axis, and a tip offset."""

    arm: str
    base_rotation: np.ndarray      # (3, 3): base_link -> frame before the first joint
    base_position_m: np.ndarray    # (3,)
    joint_rotations: np.ndarray    # (n, 3, 3): joint k-1 frame -> joint k origin frame (k >= 1)
    joint_offsets_m: np.ndarray    # (n, 3)
    axes: np.ndarray               # (n, 3) unit axes in each joint's frame
    tip_rotation: np.ndarray       # (3, 3): last joint frame -> end-effector link
    tip_offset_m: np.ndarray       # (3,)


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw to a rotation matrix (Rz(yaw) Ry(pitch) Rx(roll))."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _origin(joint: ET.Element) -> tuple[np.ndarray, np.ndarray]:
    """A URDF joint's origin as (rotation (3, 3), translation (3,))."""
    el = joint.find("origin")
    xyz = np.fromstring(el.get("xyz", "0 0 0"), sep=" ") if el is not None else np.zeros(3)
    rpy = np.fromstring(el.get("rpy", "0 0 0"), sep=" ") if el is not None else np.zeros(3)
    return _rpy_matrix(rpy), xyz


def parse_chain(arm: str, urdf_path: Path = URDF_PATH) -> Chain:
    """Walk the URDF from the end-effector link up to base_link and build the arm's chain."""
    if arm not in ARM_JOINTS:
        raise KinematicsError(f"arm must be 'right' or 'left', got {arm!r}")
    root = ET.parse(urdf_path).getroot()
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    path: list[ET.Element] = []
    link = END_EFFECTOR_LINK[arm]
    while link in by_child:
        joint = by_child[link]
        path.append(joint)
        link = joint.find("parent").get("link")
    path.reverse()  # base_link -> end effector
    revolute = [j for j in path if j.get("type") in ("revolute", "continuous")]
    if [j.get("name") for j in revolute] != list(ARM_JOINTS[arm]):
        raise KinematicsError(f"URDF chain to {END_EFFECTOR_LINK[arm]} has joints "
                              f"{[j.get('name') for j in revolute]}, the joint table says {ARM_JOINTS[arm]}")
    # Fold fixed joints into the transform that precedes the next revolute joint (or the tip).
    rot, pos = np.eye(3), np.zeros(3)
    pre: list[tuple[np.ndarray, np.ndarray]] = []
    axes = []
    for joint in path:
        r, t = _origin(joint)
        pos, rot = pos + rot @ t, rot @ r
        if joint.get("type") in ("revolute", "continuous"):
            pre.append((rot, pos))
            axis_el = joint.find("axis")
            axis = np.fromstring(axis_el.get("xyz", "1 0 0"), sep=" ") if axis_el is not None else np.array([1.0, 0, 0])
            axes.append(axis / np.linalg.norm(axis))
            rot, pos = np.eye(3), np.zeros(3)
    return Chain(arm=arm, base_rotation=pre[0][0], base_position_m=pre[0][1],
                 joint_rotations=np.array([np.eye(3)] + [r for r, _ in pre[1:]]),
                 joint_offsets_m=np.array([np.zeros(3)] + [p for _, p in pre[1:]]),
                 axes=np.array(axes), tip_rotation=rot, tip_offset_m=pos)


@functools.lru_cache(maxsize=None)
def chain(arm: str) -> Chain:
    """The arm's chain, parsed from the URDF on first use."""
    return parse_chain(arm)


@functools.lru_cache(maxsize=None)
def _steps(arm: str) -> tuple[tuple, ...]:
    """Per joint, from the tip back to the base: (axis, plane-rotation indices or None, rot or None, offset)."""
    ch = chain(arm)
    out = []
    for k in range(len(ch.axes) - 1, -1, -1):
        axis = ch.axes[k]
        main = np.flatnonzero(np.abs(axis) > 1e-12)
        plane = None
        if len(main) == 1:  # a coordinate axis: a plane rotation (the usual case in a URDF)
            i = int(main[0])
            plane = ((i + 1) % 3, (i + 2) % 3, 1.0 if axis[i] > 0 else -1.0)
        rot = ch.joint_rotations[k] if k else ch.base_rotation
        offset = ch.joint_offsets_m[k] if k else ch.base_position_m
        out.append((k, axis, plane, None if np.allclose(rot, np.eye(3), atol=0, rtol=0) else rot, offset))
    return tuple(out)


def _rotate(v: list, axis: np.ndarray, plane, c: np.ndarray, s: np.ndarray) -> list:
    """Rotate vectors given as components [x, y, z] about a unit axis (cos c, sin s of the angle)."""
    if plane is not None:
        a, b, sign = plane
        s = s if sign > 0 else -s
        out = list(v)
        out[a], out[b] = v[a] * c - v[b] * s, v[a] * s + v[b] * c
        return out
    x, y, z = v
    ax, ay, az = axis
    d = (ax * x + ay * y + az * z) * (1.0 - c)  # Rodrigues' formula
    return [x * c + (ay * z - az * y) * s + ax * d, y * c + (az * x - ax * z) * s + ay * d,
            z * c + (ax * y - ay * x) * s + az * d]


def _transform(v: list, rot: np.ndarray | None, offset: np.ndarray) -> list:
    """rot @ v + offset for vectors given as components, skipping identity and zero parts."""
    if rot is not None:
        v = [rot[r, 0] * v[0] + rot[r, 1] * v[1] + rot[r, 2] * v[2] for r in range(3)]
    return [v[r] + offset[r] if offset[r] != 0.0 else v[r] for r in range(3)]


def forward(arm: str, q: np.ndarray) -> np.ndarray:
    """End-effector positions (..., 3) in metres, base frame, for joint angles ``q`` (..., 4) in rad."""
    q = np.asarray(q, dtype=float)
    ch = chain(arm)
    n = len(ch.axes)
    if q.shape[-1:] != (n,):
        raise KinematicsError(f"q must have shape (..., {n}), got {q.shape}")
    c, s = np.cos(q), np.sin(q)
    # Carry the tip point from the last joint's frame back to the base frame.
    tip_rot = None if np.array_equal(ch.tip_rotation, np.eye(3)) else ch.tip_rotation
    v = _transform([np.zeros(q.shape[:-1])] * 3, tip_rot, ch.tip_offset_m)
    for k, axis, plane, rot, offset in _steps(arm):
        v = _rotate(v, axis, plane, c[..., k], s[..., k])
        v = _transform(v, rot, offset)
    return np.stack(v, axis=-1)


def _cross(a: np.ndarray, v: list) -> list:
    """a x v for a constant vector a (3,) and vectors given as components [x, y, z]."""
    return [a[1] * v[2] - a[2] * v[1], a[2] * v[0] - a[0] * v[2], a[0] * v[1] - a[1] * v[0]]


def jacobian(arm: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """End-effector positions (..., 3) and their analytic Jacobian d p / d q (..., 3, 4) in m/rad.

    Column k of a revolute chain is axis_k x (p - origin_k); it is formed in joint k's frame
    on the way back from the tip (as in :func:`forward`) and turned on into the base frame
    together with the tip point (slot n of the same arrays).
    """
    q = np.asarray(q, dtype=float)
    ch = chain(arm)
    n = len(ch.axes)
    if q.shape[-1:] != (n,):
        raise KinematicsError(f"q must have shape (..., {n}), got {q.shape}")
    c, s = np.cos(q)[..., None], np.sin(q)[..., None]
    tip_rot = None if np.array_equal(ch.tip_rotation, np.eye(3)) else ch.tip_rotation
    tip = _transform([np.zeros(q.shape[:-1])] * 3, tip_rot, ch.tip_offset_m)
    v = [np.zeros(q.shape[:-1] + (n + 1,)) for _ in range(3)]  # slots 0..n-1: columns; slot n: the tip
    for r in range(3):
        v[r][..., n] = tip[r]
    for k, axis, plane, rot, offset in _steps(arm):
        col = _cross(axis, [v[r][..., n] for r in range(3)])  # tip relative to joint k's origin
        for r in range(3):
            v[r][..., k] = col[r]
        v = _rotate(v, axis, plane, c[..., k, :], s[..., k, :])
        if rot is not None:
            v = [rot[r, 0] * v[0] + rot[r, 1] * v[1] + rot[r, 2] * v[2] for r in range(3)]
        for r in range(3):
            if offset[r] != 0.0:
                v[r][..., n] += offset[r]
    out = np.stack(v, axis=-2)  # (..., 3, n + 1)
    return out[..., n], out[..., :n]


@functools.lru_cache(maxsize=None)
def _mirror_signs() -> np.ndarray:
    """Per joint: +1 if the left axis mirrors the right one at equal angle, -1 if at negated angle."""
    right, left = chain("right"), chain("left")
    reflect = np.diag([1.0, -1.0, 1.0])
    signs = []
    for k, (a_r, a_l) in enumerate(zip(right.axes, left.axes)):
        mirrored = -reflect @ a_r  # a reflection reverses rotations: R(a, q) -> R(-Ma, q)
        if np.allclose(a_l, mirrored, atol=1e-9):
            signs.append(1.0)
        elif np.allclose(a_l, -mirrored, atol=1e-9):
            signs.append(-1.0)
        else:
            raise KinematicsError(f"joint {k} of the left arm is not a mirror of the right one's axis")
    return np.array(signs)


def mirror_to_other_arm(q: np.ndarray) -> np.ndarray:
    """Joint angles (..., 4) for the other arm that put its hand at the mirror image of this arm's.

    The mirror is the body's sagittal plane (the base frame's x-z plane); the map is its own
    inverse, so it takes a right trajectory to the left and back.
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (4,):
        raise KinematicsError(f"q must have shape (..., 4), got {q.shape}")
    return q * _mirror_signs()
