"""The sensing pipeline for one frame: human search, then glove tracking, timed per stage.

Both run on the frame reduced to at most ``sensing.process_width`` px wide; the glove's centre is
refined at full resolution (``resolution.py``). Messages are in the frame's own pixels.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from common.config.camera import CameraConfig
from common.config.perception import SensingConfig, Ssga1Config
from common.messages import CameraFrame, HandSample, HumanObservation
from sensing_cpu.hand_tracker import HandResult, HandTracker
from sensing_cpu.human_search import HumanSearch, Person
from sensing_cpu.resolution import FullResolutionGlove, reduce, reduction_factor


@dataclass
class FrameResult:
    human: HumanObservation
    hand: HandSample
    stage_ms: dict[str, float] = field(default_factory=dict)
    #: ``person`` and ``tracked`` are in the reduced frame's pixels: ``scale`` full-resolution px each.
    person: Person | None = None
    tracked: HandResult | None = None
    scale: int = 1


class SensingPipeline:
    """Human search and glove tracking on RGB frames; the image size may change between frames."""

    def __init__(self, cfg: SensingConfig, ga: Ssga1Config, hfov_deg: float = CameraConfig.hfov_deg) -> None:
        """``hfov_deg``: the camera's horizontal field of view, [camera] hfov_deg."""
        self.cfg, self.ga_cfg = cfg, ga
        self.human = HumanSearch(cfg, hfov_deg)
        self.hand: HandTracker | None = None
        self._full: FullResolutionGlove | None = None

    def _tracker_for(self, width: int, height: int) -> HandTracker:
        if self.hand is None or (self.hand.width, self.hand.height) != (width, height):
            self.hand = HandTracker(self.cfg, self.ga_cfg, width, height)
        return self.hand

    def process(self, frame: CameraFrame, head: tuple[float, float] | None = None) -> FrameResult:
        """One frame; ``head`` (azimuth, elevation) rad is where the head's servos say the camera looked."""
        image = np.ascontiguousarray(frame.image)
        h, w = image.shape[:2]
        t0 = time.perf_counter()
        k = reduction_factor(w, self.cfg.process_width)
        small = reduce(image, k)
        person = self.human.update(small, head)
        t1 = time.perf_counter()
        tracker = self._tracker_for(small.shape[1], small.shape[0])
        tracked = tracker.track(small, person, self.human.changed, self.human.person_mask)
        u, v = tracked.u, tracked.v
        if tracked.found and k > 1:
            if self._full is None or self._full.k != k:
                self._full = FullResolutionGlove(tracker.colour, k)
            u, v = self._full.refine(image, tracker.mask, tracked.match, tracker.refine_scale)
        t2 = time.perf_counter()
        human = HumanObservation(frame=frame.frame, stamp=frame.stamp, detected=person is not None,
                                 bbox=[c * k for c in person.bbox] if person else None,
                                 centroid=[c * k for c in person.centroid] if person else None)
        hand = HandSample(frame=frame.frame, stamp=frame.stamp, found=tracked.found,
                          u=round(u, 3) if tracked.found else None, v=round(v, 3) if tracked.found else None,
                          score=round(float(tracked.score), 4), width=w, height=h,
                          r_px=round(tracked.match.r * k, 2) if tracked.found and tracked.match else None)
        stage_ms = {"human": (t1 - t0) * 1e3, "hand": (t2 - t1) * 1e3, "total": (t2 - t0) * 1e3}
        return FrameResult(human, hand, stage_ms, person, tracked, k)
