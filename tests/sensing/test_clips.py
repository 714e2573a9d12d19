"""Scenes written as video clips: the ``file:`` camera reads back every pixel, the truth sidecar keeps every frame,
and a run's hand samples are scored against it (in-process and by the command line)."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from common.config.perception import SensingConfig
from common.messages import HandSample
from evaluation.clips import read_clip, read_truth, score_hands, truth_path, write_clip
from helpers import REPO
from sensing_cpu.sources import SourceContext, open_source


@pytest.fixture(scope="module")
def clip(scene_frames, tmp_path_factory):
    frames = scene_frames("fixed_walk_in")[100:160]  # the person arrives and raises the glove
    path, _ = write_clip(frames, tmp_path_factory.mktemp("clip") / "walk_in.avi", scene="fixed_walk_in")
    return path, frames


def test_the_file_camera_reads_the_clip_pixel_for_pixel(clip):
    path, frames = clip
    spec = f"file:{path}"
    with open_source(spec, SourceContext(SensingConfig(camera=spec, realtime=False))) as src:
        images = []
        while (frame := src.read(0.1)) is not None:
            assert frame.frame == len(images)
            images.append(frame.image)
    assert len(images) == len(frames)
    assert all(np.array_equal(a, image) for a, (_, image, _) in zip(images, frames))
    assert all(np.array_equal(a, b) for a, b in zip(read_clip(path), images))


def test_the_sidecar_has_every_frame_numbered_as_the_file_camera_does(clip):
    path, frames = clip
    header, rows = read_truth(truth_path(path))
    assert header["scene"] == "fixed_walk_in" and header["frames"] == len(frames) == len(rows)
    assert (header["width"], header["height"], header["fps"]) == (160, 120, 30.0)
    assert [r["frame"] for r in rows] == list(range(len(frames)))
    assert [r["glove"] for r in rows] == [truth["glove"] for _, _, truth in frames]


def perfect(rows) -> list[HandSample]:
    """The hand samples of a tracker that is always right."""
    return [HandSample(frame=r["frame"], stamp=r["frame"] / 30, found=bool(r["glove"] and r["glove"]["visible"]),
                       u=r["glove"]["u"] if r["glove"] and r["glove"]["visible"] else None,
                       v=r["glove"]["v"] if r["glove"] and r["glove"]["visible"] else None) for r in rows]


def test_scoring_samples_against_the_truth(clip):
    _, rows = read_truth(truth_path(clip[0]))
    best = score_hands(perfect(rows), rows)
    assert best["visible_frames"] > 20 and best["found_rate"] == 1.0 and best["median_px"] == 0.0
    assert best["missing"] == 0 and best["false_glove_rate"] == 0.0
    # A glove reported in every frame at the image corner furthest from the glove: where there is none, or far off.
    far = [HandSample(frame=r["frame"], stamp=0.0, found=True, u=159.0 if (r["glove"] or {}).get("u", 0) < 80 else 0.0,
                      v=119.0 if (r["glove"] or {}).get("v", 0) < 60 else 0.0) for r in rows]
    assert score_hands(far, rows)["false_glove_rate"] == 1.0
    assert score_hands([], rows)["missing"] == len(rows)


def test_the_command_line_scores_a_file_of_samples(clip, tmp_path):
    truth = truth_path(clip[0])
    _, rows = read_truth(truth)
    hands = tmp_path / "hands.jsonl"
    hands.write_text("".join(h.encode().decode() + "\n" for h in perfect(rows)))
    out = subprocess.run([sys.executable, "-m", "evaluation.clips", "score", str(truth), "--hands", str(hands)],
                         capture_output=True, text=True, timeout=60, check=True, cwd=REPO)
    assert json.loads(out.stdout)["found_rate"] == 1.0
