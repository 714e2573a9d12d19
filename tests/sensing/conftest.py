"""Shared fixtures of the sensing tests: sim frame sequences rendered once per session, and a scorer."""
from __future__ import annotations

from typing import Any, Callable

import numpy as np
import pytest

from common.config import load_config
from common.messages import CameraFrame
from sensing_cpu.pipeline import FrameResult, SensingPipeline
from sim.frames import render_sequence

#: 30 s at 30 Hz: the walk-in, then four gestures with pauses (hand hidden) between them.
N_FRAMES = 900


def run_pipeline(frames: list[tuple[int, np.ndarray, dict]], **sensing: Any) -> list[tuple[FrameResult, dict]]:
    """Feed rendered frames through a fresh pipeline; pair every result with its truth."""
    cfg = load_config(overrides=[f"sensing.{k}={v}" for k, v in sensing.items()])
    pipe = SensingPipeline(cfg.sensing, cfg.ssga1)
    return [(pipe.process(CameraFrame(i, i / 30.0, img)), truth) for i, img, truth in frames]


_cache: dict[str, list] = {}


@pytest.fixture(scope="session")
def sequence() -> Callable[..., list[tuple[int, np.ndarray, dict]]]:
    """``sequence(name, n, **options)``: frames of a named scene variant, rendered once per session."""
    def get(name: str, n: int = N_FRAMES, **options: Any) -> list[tuple[int, np.ndarray, dict]]:
        if name not in _cache:
            _cache[name] = list(render_sequence(load_config().sim, n, **options))
        return _cache[name]
    return get
