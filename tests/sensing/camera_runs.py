"""Run a named scene's frames through a fresh sensing pipeline as its camera motion model would get them (head
poses only for the ``head`` model), and score the run: glove, false gloves, person box, view turns."""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from common.config import load_config
from common.messages import CameraFrame
from evaluation.tracking import GloveScore, iou
from sensing_cpu.pipeline import FrameResult, SensingPipeline
from sim.scenes import head_pose


@dataclass
class Step:
    """One frame's result, its truth, and how far the view turned in it (``HumanSearch.view_turn``, rad)."""

    result: FrameResult
    truth: dict[str, Any]
    view_turn: tuple[float, float]


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return json.dumps(value) if isinstance(value, str) else str(value)


def run(frames: list[tuple[int, np.ndarray, dict]], *, head_poses: bool = False, **sensing: Any) -> list[Step]:
    """Feed frames through a fresh pipeline with ``sensing`` config values (e.g. ``camera_motion="fixed"``);
    with ``head_poses`` each frame comes with the head pose its truth records, as the robot's servos say."""
    cfg = load_config(overrides=[f"sensing.{k}={_toml(v)}" for k, v in sensing.items()])
    pipe = SensingPipeline(cfg.sensing, cfg.ssga1, cfg.camera.hfov_deg)
    steps = []
    for i, image, truth in frames:
        result = pipe.process(CameraFrame(i, i / 30.0, image), head_pose(truth) if head_poses else None)
        steps.append(Step(result, truth, tuple(float(x) for x in pipe.human.view_turn)))
    return steps


def score(steps: list[Step], settled_from: int = 0) -> dict[str, Any]:
    """Glove figures (``GloveScore``), the share of frames from ``settled_from`` on with a person box of IoU >= 0.5,
    and the frames that reported a view turn."""
    glove = GloveScore()
    for s in steps:
        glove.add(s.result.hand.found, s.result.hand.u, s.result.hand.v, s.truth["glove"])
    boxes = [iou(s.result.human.bbox, s.truth["person_bbox"]) for s in steps[settled_from:]
             if s.truth["person_bbox"] is not None]
    turned = [s.truth["frame"] for s in steps if s.view_turn != (0.0, 0.0)]
    return dict(glove.summary(), person_iou_ok=float(np.mean(np.array(boxes) >= 0.5)) if boxes else float("nan"),
                view_turn_frames=len(turned), first_turns=turned[:10])


def brief(summary: dict[str, Any]) -> str:
    """The figures a failing assert shows."""
    keys = ("found_rate", "median_px", "p95_px", "false_glove_rate", "false_glove_frames", "visible_frames",
            "person_iou_ok", "view_turn_frames", "first_turns")
    return ", ".join(f"{k}={summary[k]:.3f}" if isinstance(summary[k], float) else f"{k}={summary[k]}" for k in keys)
