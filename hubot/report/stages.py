"""What the report's Figs. 3 and 4 show: recorded camera frames replayed into a fresh sensing pipeline.

The live sensing process keeps none of its intermediate images. The report replays the recorded
frames in order, from the first one, into a new ``SensingPipeline`` built from the session's
config, each with the head pose recorded before it (looked up as the live process does), and
keeps human search's stages and the glove tracker's state at one frame. The replay sees every
recorded frame, where the live process may have dropped some while busy, so its detections can
differ a little from the recorded ones.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Iterator

import numpy as np

from common.config.motion import MotionConfig
from common.config.perception import SensingConfig, Ssga1Config
from common.errors import MessageError
from common.messages import CameraFrame, HeadPose
from hubot import mcap_io
from hubot.report.session import Session
from sensing_cpu.head_prior import HeadPrior, pose_wait_s
from sensing_cpu.pipeline import SensingPipeline
from sensing_cpu.resolution import reduce as downscale

#: From the frame asked for, look this many frames on for one where the person and the glove are both found.
LOOK_ON_FRAMES = 90

Frame = tuple[int, np.ndarray, "tuple[float, float] | None"]


@dataclass
class Stages:
    """One frame through human search (paper Fig. 3) and glove tracking (SSGA-1), image pixels throughout."""

    frame: int
    image: np.ndarray              # A: the camera frame as search saw it (RGB uint8, at most process_width wide)
    reduced: np.ndarray            # B: the frame in reduced colours (the frame itself with the reduction off)
    memory: np.ndarray             # the long-term memory as the camera sees it now, in the same colours
    difference: np.ndarray         # C: the difference, max over R, G, B (uint8)
    foreground: np.ndarray         # D: after the threshold and the morphological filter (0/1)
    person_mask: np.ndarray | None  # E: the largest region, the person (0/1)
    bbox: list[float] | None       # E: its box [x, y, w, h]
    levels: int                    # colour_levels of the run (0 or 256: off)
    threshold: int                 # difference_threshold
    glove_colour: np.ndarray       # the HSV threshold mask (0/1)
    glove_mask: np.ndarray         # what SSGA-1 searched: glove colour that moves, on the glove's blob (0/1)
    population: np.ndarray | None  # SSGA-1's templates (n, 3): centre u, v and half-side r, pixels
    fitness: np.ndarray | None     # their fitness
    glove: tuple[float, float, float, float] | None  # the refined match (u, v, r, score) when found
    region: tuple[int, int, int, int] | None         # the search window (x0, y0, x1, y1)


def replay(frames: Iterable[Frame], sensing: SensingConfig, ssga1: Ssga1Config, hfov_deg: float, target: int,
           look_on: int = LOOK_ON_FRAMES) -> Stages | None:
    """Run ``frames`` (number, RGB, head pose or None) through a fresh pipeline (``hfov_deg``: [camera]); the
    stages at the first frame from ``target`` on (within ``look_on`` frames) with the person and the glove
    found, else with the person found; None if neither (or no frame reached ``target``)."""
    pipe = SensingPipeline(sensing, ssga1, hfov_deg)
    fallback = None
    for number, image, head in frames:
        if number > target + look_on:
            break
        watch = number >= target
        pipe.human.keep_stages, pipe.human.stages = watch, None
        r = pipe.process(CameraFrame(number, 0.0, image), head)
        if not watch or r.person is None or pipe.human.stages is None:
            continue
        stages = _stages(number, image, pipe, r)
        if stages.glove is not None:
            return stages
        fallback = fallback or stages
    return fallback


def _stages(number: int, image: np.ndarray, pipe: SensingPipeline, r) -> Stages:
    """The stages as search saw them: on the frame reduced to ``sensing.process_width``, in its pixels."""
    human, hand = pipe.human, pipe.hand
    image = downscale(image, r.scale) if r.scale > 1 else image
    kept = human.stages
    ga = hand.ga
    m = r.tracked.match if r.tracked is not None and r.tracked.found else None
    return Stages(number, image.copy(), kept["reduced"].copy(), kept["memory"].copy(), kept["difference"].copy(),
                  human.foreground.copy(), None if human.person_mask is None else human.person_mask.copy(),
                  list(r.person.bbox), human.reduce.levels, pipe.cfg.difference_threshold,
                  hand.colour.mask(image), hand.mask.copy(),
                  None if ga.pop is None else ga.pop.copy(), None if ga.fit is None else ga.fit.copy(),
                  None if m is None else (m.u, m.v, m.r, m.score), r.tracked.region if r.tracked else None)


def session_frames(s: Session, use_head_pose: bool = True, head_pose_rate_hz: float = MotionConfig.head_pose_rate_hz) -> Iterator[Frame]:
    """The recorded camera frames in order, each with the head pose the live process took for it (None without one):
    from the poses recorded before it and those within the wait for the pose after it (``head_prior.pose_wait_s``
    at the run's ``motion.head_pose_rate_hz``)."""
    clock = [0.0]
    prior = HeadPrior(0.0, clock=lambda: clock[0])
    heads = iter(sorted(s.heads, key=lambda h: h[0]) if use_head_pose else ())
    pending = next(heads, None)
    wait_s = pose_wait_s(head_pose_rate_hz)
    for number in sorted(s.camera):
        t_s = s.camera_t_ns.get(number, 0) / 1e9
        while pending is not None and pending[0] / 1e9 <= t_s + wait_s:
            clock[0] = pending[0] / 1e9
            try:
                prior.add(HeadPose.decode(pending[1]))
            except MessageError:
                pass  # a pose the live process would have rejected too
            pending = next(heads, None)
        try:
            image = mcap_io.decode_camera(s.camera[number]).image
        except MessageError:
            continue
        yield number, image, prior.for_frame(t_s) if use_head_pose else None


def pick_frame(s: Session) -> int | None:
    """The frame to show: the middle of the first learned gesture's frames with the glove found, else the
    first frame with the glove found, else the middle recorded frame."""
    learned = [e for e in s.episodes if e.result in ("trial", "recognised")]
    for e in learned[:1]:
        found = [f for f in range(e.frames[0], e.frames[1] + 1)
                 if (s.hands.get(f) or {}).get("found") and f in s.camera]
        if found:
            return found[len(found) // 2]
    found = sorted(f for f, h in s.hands.items() if h.get("found") and f in s.camera)
    if found:
        return found[0]
    frames = sorted(s.camera)
    return frames[len(frames) // 2] if frames else None
