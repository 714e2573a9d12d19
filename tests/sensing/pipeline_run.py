"""Run sim-rendered frames through a fresh sensing pipeline, for the sensing tests."""
from __future__ import annotations

from typing import Any

import numpy as np

from common.config import load_config
from common.messages import CameraFrame
from sensing_cpu.pipeline import FrameResult, SensingPipeline


def run_pipeline(frames: list[tuple[int, np.ndarray, dict]], **sensing: Any) -> list[tuple[FrameResult, dict]]:
    """Feed rendered frames through a fresh pipeline; pair every result with its truth."""
    cfg = load_config(overrides=[f"sensing.{k}={v}" for k, v in sensing.items()])
    pipe = SensingPipeline(cfg.sensing, cfg.ssga1, cfg.camera.hfov_deg)
    return [(pipe.process(CameraFrame(i, i / 30.0, img)), truth) for i, img, truth in frames]
