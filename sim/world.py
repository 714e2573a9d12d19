"""The scene around the robot: the room, the simulated person with the blue glove, and the head camera.

``step(t)`` only records the time (it runs at the physics rate); ``render()`` poses the person
for that time, renders the head camera from the camera link's pose and computes the truth by
projecting the glove centre with the same matrices.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pybullet as p

from common.camera import CameraModel
from common.config.camera import CameraConfig
from common.config.sim import SimConfig
from sim.head_camera import HeadCamera
from sim.person import GLOVE_RADIUS_M, PersonBody
from sim.robot import SimRobot
from sim.room import body, build_room
from sim.script import Script

#: The glove counts as visible when this fraction of its disc shows in the image.
VISIBLE_FRACTION = 0.5
OCCLUDER = (0.45, 0.45, 0.45, 1)
OCCLUDER_HALF_M = 0.03


class World:
    """Room, person and head camera in one PyBullet client (seeded by ``cfg.seed``).

    ``hfov_deg``: the head camera's horizontal field of view, [camera] hfov_deg.
    """

    def __init__(self, client: int, robot: SimRobot, cfg: SimConfig, hfov_deg: float = CameraConfig.hfov_deg) -> None:
        self.client, self.robot, self.cfg = client, robot, cfg
        self.camera = HeadCamera(client, robot, CameraModel(hfov_deg, cfg.camera_width, cfg.camera_height))
        self.room = build_room(client, clutter=cfg.clutter, distractor=cfg.distractor)
        self.person = PersonBody(client) if cfg.person_enabled else None
        self.script = Script(cfg)
        self.brightness = cfg.brightness
        self.occluding = False
        self._occluder: int | None = None
        self.t_s = 0.0
        self.state = "absent"
        ids = self.person.ids if self.person else set()
        # One False past the last id: bodies made after the person (scene props) clip onto it, not onto the person.
        self._person_lut = np.zeros(max(ids | {0}) + 3, dtype=bool)
        for i in ids:
            self._person_lut[i + 1] = True  # index seg + 1, so "nothing" (-1) maps to 0
        self._glove_id = self.person.glove if self.person else -2
        #: The segmentation mask of the last render (body unique ids, -1 for nothing): scene props' truth.
        self.seg: np.ndarray | None = None

    def step(self, sim_time_s: float) -> None:
        """Called every physics step: remember the time only (the bodies move in ``render``)."""
        self.t_s = sim_time_s

    def set_occluder(self, on: bool) -> None:
        """Put a grey plate in front of the left half of the glove (as the camera sees it), or take it away."""
        self.occluding = on
        if on and self._occluder is None:
            self._occluder = body(self.client, p.GEOM_BOX, (0.003, OCCLUDER_HALF_M, 0.05), (0, 0, -5), OCCLUDER)

    def _pose_person(self) -> dict[str, Any] | None:
        if self.person is None:
            self.state = "absent"
            return None
        seg = self.script.segment(self.t_s)
        self.state = seg.kind
        if seg.kind == "absent":
            self.person.hide()
            return None
        xy = self.script.person_xy(self.t_s)
        # The person faces the robot from the spot they stand on or walk to (so the default walk-in,
        # to the spot straight ahead, is a sideways walk facing the robot).
        yaw = float(np.arctan2(seg.base1[1], seg.base1[0]))
        self.person.pose((float(xy[0]), float(xy[1])), seg.at(self.t_s), self.t_s, self.script.moving(self.t_s), yaw)
        if seg.kind == "gesture":
            return {"name": seg.gesture, "phase": round(seg.phase(self.t_s), 4)}
        return None

    def _place_occluder(self) -> None:
        if self._occluder is None:
            return
        if not self.occluding or self.person is None:
            p.resetBasePositionAndOrientation(self._occluder, [0, 0, -5], [0, 0, 0, 1], physicsClientId=self.client)
            return
        eye, glove = self.camera.eye, self.person.glove_world
        k = 0.7  # the plate sits 70 % of the way to the glove, covering its image-left (+y) half
        centre = eye + k * (glove - eye) + [0.0, OCCLUDER_HALF_M, 0.0]  # its edge on the line of sight
        p.resetBasePositionAndOrientation(self._occluder, centre.tolist(), [0, 0, 0, 1], physicsClientId=self.client)

    def render(self) -> tuple[np.ndarray, dict[str, Any]]:
        """The camera image (h, w, 3) uint8 RGB and its truth: glove pixel, person box, gesture."""
        gesture = self._pose_person()
        self.camera.update_pose()
        self._place_occluder()
        rgb, seg = self.camera.render()
        self.seg = seg
        if self.brightness != 1.0:
            rgb = np.clip(rgb.astype(np.float32) * self.brightness, 0, 255).astype(np.uint8)
        return rgb, {"glove": self._glove_truth(seg), "person_bbox": self._person_bbox(seg), "gesture": gesture,
                     "person": self._person_truth(seg)}

    def _person_truth(self, seg: np.ndarray) -> dict[str, Any] | None:
        """Where the person is: their state, world place and bearing, and their centroid in the image."""
        if self.person is None:
            return None
        xy = self.script.person_xy(self.t_s)
        mask = self._person_mask(seg)
        rows, cols = np.nonzero(mask)
        centroid = [round(float(cols.mean()) + 0.5, 2), round(float(rows.mean()) + 0.5, 2)] if len(rows) else None
        return {"state": self.state, "xy_m": [round(float(xy[0]), 3), round(float(xy[1]), 3)],
                "bearing_rad": round(float(np.arctan2(xy[1], xy[0])), 4), "centroid_px": centroid,
                "pixels": int(len(rows))}

    def _person_mask(self, seg: np.ndarray) -> np.ndarray:
        idx = np.clip(seg + 1, 0, len(self._person_lut) - 1)
        return self._person_lut[idx] & (seg >= 0)

    def _glove_truth(self, seg: np.ndarray) -> dict[str, Any] | None:
        if self.person is None:
            return None
        uv, depth = self.camera.project(self.person.glove_world[None, :])
        u, v = float(uv[0, 0]), float(uv[0, 1])
        radius_px = self.camera.focal_px * GLOVE_RADIUS_M / max(float(depth[0]), 1e-3)
        shown = int(np.count_nonzero(seg == self._glove_id))
        fraction = min(1.0, shown / max(np.pi * radius_px ** 2, 1.0))
        inside = 0.0 <= u < self.camera.width and 0.0 <= v < self.camera.height and depth[0] > 0
        return {"u": round(u, 3), "v": round(v, 3), "visible": bool(inside and fraction >= VISIBLE_FRACTION),
                "fraction": round(fraction, 3), "radius_px": round(radius_px, 2)}

    def _person_bbox(self, seg: np.ndarray) -> list[float] | None:
        mask = self._person_mask(seg)
        rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
        if len(rows) == 0:
            return None
        return [float(cols[0]), float(rows[0]), float(cols[-1] - cols[0] + 1), float(rows[-1] - rows[0] + 1)]

    def describe(self) -> dict[str, Any]:
        """A small summary for hubot/sim/state."""
        xy = self.script.person_xy(self.t_s)
        return {"person": self.state, "person_xy_m": [round(float(xy[0]), 3), round(float(xy[1]), 3)],
                "t_s": round(self.t_s, 3), "gestures": self.script.names,
                "distractor": self.cfg.distractor, "brightness": self.brightness, "occluding": self.occluding,
                "camera": [self.cfg.camera_width, self.cfg.camera_height], "seed": self.cfg.seed}
