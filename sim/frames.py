"""A pure frame generator for tests and benchmarks: the World in its own DIRECT client, no Zenoh, no clock."""
from __future__ import annotations

import dataclasses
from typing import Any, Callable, Iterator

import numpy as np
import pybullet as p

from common.config.sim import SimConfig
from sim.robot import SimRobot
from sim.world import World


def render_sequence(cfg: SimConfig, n_frames: int, *, start_s: float = 0.0,
                    occlude: Callable[[int], bool] | None = None,
                    brightness: Callable[[int], float] | None = None,
                    **overrides: Any) -> Iterator[tuple[int, np.ndarray, dict[str, Any]]]:
    """Yield (frame, image, truth) at the camera rate; ``occlude(i)``/``brightness(i)`` vary the scene per frame.

    ``overrides`` replace SimConfig fields (e.g. ``distractor=True``, ``camera_width=320``).
    """
    if overrides:
        cfg = dataclasses.replace(cfg, **overrides)
    client = p.connect(p.DIRECT)
    try:
        world = World(client, SimRobot(client), cfg)
        for i in range(n_frames):
            world.step(start_s + i / cfg.camera_rate_hz)
            if occlude is not None:
                world.set_occluder(occlude(i))
            if brightness is not None:
                world.brightness = brightness(i)
            image, truth = world.render()
            yield i, image, dict(truth, frame=i)
    finally:
        p.disconnect(client)
