"""Shared fixtures of the sensing tests: sim frame sequences rendered once per session (the pipeline
runner is in ``pipeline_run.py``: a module named ``conftest`` is ambiguous when several test folders run)."""
from __future__ import annotations

from typing import Any, Callable

import numpy as np
import pytest

from common.config import load_config
from sim.frames import render_sequence

#: 30 s at 30 Hz: the walk-in, then four gestures with pauses (hand hidden) between them.
N_FRAMES = 900


_cache: dict[str, list] = {}


@pytest.fixture(scope="session")
def sequence() -> Callable[..., list[tuple[int, np.ndarray, dict]]]:
    """``sequence(name, n, **options)``: frames of a named scene variant, rendered once per session."""
    def get(name: str, n: int = N_FRAMES, **options: Any) -> list[tuple[int, np.ndarray, dict]]:
        if name not in _cache:
            # The scenes' timelines (occlusion windows, gesture frames) were laid out with each gesture
            # shown twice in a row; keep them so whatever the sim's default.
            options.setdefault("gesture_repetitions", 2)
            _cache[name] = list(render_sequence(load_config().sim, n, **options))
        return _cache[name]
    return get


_scenes: dict[str, list] = {}
_runs: dict[tuple, list] = {}


@pytest.fixture(scope="session")
def scene_frames() -> Callable[[str], list[tuple[int, np.ndarray, dict]]]:
    """``scene_frames(name)``: the frames of a named scene (``sim/scenes.py``), rendered once per session."""
    from sim.scenes import render_named

    return lambda name: render_named(name, _scenes)


@pytest.fixture(scope="session")
def scene_run(scene_frames) -> Callable[..., list]:
    """``scene_run(name, **sensing)``: a scene's frames through a fresh pipeline (``camera_runs.run``) under the
    scene's own camera motion model unless ``camera_motion`` is given, head poses for the ``head`` model; each
    run once per session, shared by the tests that score it."""
    from camera_runs import run
    from sim.scenes import scene

    def get(name: str, **sensing: Any) -> list:
        sensing.setdefault("camera_motion", scene(name).model)
        key = (name, tuple(sorted(sensing.items())))
        if key not in _runs:
            _runs[key] = run(scene_frames(name), head_poses=sensing["camera_motion"] == "head", **sensing)
        return _runs[key]
    return get
