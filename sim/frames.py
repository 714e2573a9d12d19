"""A pure frame generator for tests and benchmarks: the World in its own DIRECT client, no Zenoh, no clock.

Beyond the World's own scene it can add what makes tracking hard: a second blue object moving
through the view, a bar passing in front of the glove, motion blur, and a head that pans.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable, Iterator, Sequence

import numpy as np
import pybullet as p

from common.config.camera import CameraConfig
from common.config.sim import SimConfig
from sim import room
from sim.robot import SimRobot
from sim.world import World

HeadPath = Callable[[float], tuple[float, float]]


class _Props:
    """The optional moving props of a sequence, placed for each (sub-)frame time."""

    def __init__(self, client: int, blue_object: bool, passer: bool, blue_follower: bool = False) -> None:
        self.client = client
        self.follower = blue_follower
        self.blue = room.body(client, p.GEOM_SPHERE, (room.BLUE_OBJECT_RADIUS_M,), (0, 0, -5),
                              room.BLUE_OBJECT_RGBA) if blue_object or blue_follower else None
        self.passer = room.body(client, p.GEOM_BOX, room.PASSER_HALF_M, (0, 0, -5),
                                room.PASSER_RGBA) if passer else None
        self._blue_at = (0.0, 0.0, -5.0)
        self._trail: list[tuple[float, np.ndarray]] = []  # the glove's recent positions (blue_follower)

    def place(self, t_s: float, world: World) -> None:
        if self.blue is not None:
            if self.follower and world.person is not None:
                self._trail.append((t_s, world.person.glove_world.copy()))
                self._trail = [g for g in self._trail if g[0] >= t_s - 2.0]
                self._blue_at = room.blue_follower_position(self._trail, t_s)
            else:
                self._blue_at = room.blue_object_position(t_s)
            p.resetBasePositionAndOrientation(self.blue, list(self._blue_at), [0, 0, 0, 1], physicsClientId=self.client)
        if self.passer is not None:
            p.resetBasePositionAndOrientation(self.passer, list(room.passer_position(t_s)), [0, 0, 0, 1],
                                              physicsClientId=self.client)

    def blue_truth(self, world: World) -> dict[str, Any] | None:
        """Where the blue object shows in the image as last placed (u, v, radius_px, in_view), for scoring false gloves."""
        if self.blue is None:
            return None
        uv, depth = world.camera.project(np.array([self._blue_at]))
        u, v, d = float(uv[0, 0]), float(uv[0, 1]), float(depth[0])
        r = world.camera.focal_px * room.BLUE_OBJECT_RADIUS_M / max(d, 1e-3)
        inside = d > 0 and -r <= u < world.camera.width + r and -r <= v < world.camera.height + r
        return {"u": round(u, 3), "v": round(v, 3), "radius_px": round(r, 2), "in_view": bool(inside)}


def _set_head(world: World, head: HeadPath | None, t_s: float) -> None:
    if head is None:
        return
    pan, tilt = head(t_s)
    idx = world.robot.link_index  # joint i moves link i
    p.resetJointState(world.robot.body, idx["head_pan_link"], float(pan), physicsClientId=world.client)
    p.resetJointState(world.robot.body, idx["head_tilt_link"], float(tilt), physicsClientId=world.client)


def render_sequence(cfg: SimConfig, n_frames: int, *, start_s: float = 0.0,
                    occlude: Callable[[int], bool] | None = None,
                    brightness: Callable[[int], float] | None = None,
                    blue_object: bool = False, passer: bool = False, blur_subframes: int = 1,
                    blue_follower: bool = False, noise_std: float = 0.0,
                    head: HeadPath | None = None, hfov_deg: float = CameraConfig.hfov_deg,
                    extras: Sequence[Any] = (), **overrides: Any) -> Iterator[tuple[int, np.ndarray, dict[str, Any]]]:
    """Yield (frame, image, truth) at the camera rate; ``occlude(i)``/``brightness(i)`` vary the scene per frame.

    ``blue_object``: a glove-sized blue ball moving through the view (truth["blue_object"]);
    ``blue_follower``: that ball tracing the glove's path 0.5 s behind it, touching and merging with it
    in the image at times (``room.blue_follower_position``); ``noise_std`` > 0: camera noise, Gaussian
    per pixel and channel with that standard deviation (0-255 scale, seeded by the frame number);
    ``passer``: a grey bar crossing in front of the glove; ``blur_subframes`` > 1: each image is
    the mean of that many renders spread over one frame period, centred on the frame time (the
    truth is at the frame time); ``head(t_s) -> (pan, tilt)`` rad moves the head camera;
    ``hfov_deg``: its field of view ([camera] hfov_deg).
    ``extras``: scene props (``sim/scenes.py``), each ``build(world)`` once, ``place(t_s, world)`` before every
    render and ``add_truth(truth, world)`` after the frame time's render (from ``world.seg``).
    ``overrides`` replace SimConfig fields (e.g. ``distractor=True``, ``camera_width=320``).
    """
    if overrides:
        cfg = dataclasses.replace(cfg, **overrides)
    if blur_subframes < 1:
        raise ValueError(f"blur_subframes must be >= 1, got {blur_subframes}")
    if not noise_std >= 0:
        raise ValueError(f"noise_std must be >= 0, got {noise_std}")
    client = p.connect(p.DIRECT)
    try:
        world = World(client, SimRobot(client), cfg, hfov_deg)
        props = _Props(client, blue_object, passer, blue_follower)
        for extra in extras:
            extra.build(world)
        period_s = 1.0 / cfg.camera_rate_hz
        offsets = (np.arange(blur_subframes) - (blur_subframes - 1) / 2) * period_s / blur_subframes
        centre = int(np.argmin(np.abs(offsets)))
        for i in range(n_frames):
            t_s = start_s + i * period_s
            if occlude is not None:
                world.set_occluder(occlude(i))
            if brightness is not None:
                world.brightness = brightness(i)
            acc, truth = None, None
            for k, dt in enumerate(offsets):
                world.step(t_s + dt)
                props.place(t_s + dt, world)
                for extra in extras:
                    extra.place(t_s + dt, world)
                _set_head(world, head, t_s + dt)
                image, sub_truth = world.render()
                if k == centre:
                    truth = dict(sub_truth, frame=i, blue_object=props.blue_truth(world), head=head(t_s) if head else None)
                    for extra in extras:
                        extra.add_truth(truth, world)
                acc = image.astype(np.float32) if acc is None else acc + image
            if blur_subframes > 1:
                image = np.rint(acc / blur_subframes).astype(np.uint8)
            if noise_std > 0:
                noise = np.random.default_rng(i).normal(0.0, noise_std, image.shape)
                image = np.clip(image + noise, 0, 255).astype(np.uint8)
            yield i, image, truth
    finally:
        p.disconnect(client)
