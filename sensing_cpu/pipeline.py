"""The sensing pipeline for one frame: human search, then glove tracking, timed per stage."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from common.config.perception import SensingConfig, Ssga1Config
from common.messages import CameraFrame, HandSample, HumanObservation
from sensing_cpu.hand_tracker import HandResult, HandTracker
from sensing_cpu.human_search import HumanSearch, Person


@dataclass
class FrameResult:
    human: HumanObservation
    hand: HandSample
    stage_ms: dict[str, float] = field(default_factory=dict)
    person: Person | None = None
    tracked: HandResult | None = None


class SensingPipeline:
    """Human search and glove tracking on RGB frames; the image size may change between frames."""

    def __init__(self, cfg: SensingConfig, ga: Ssga1Config) -> None:
        self.cfg, self.ga_cfg = cfg, ga
        self.human = HumanSearch(cfg)
        self.hand: HandTracker | None = None

    def _tracker_for(self, width: int, height: int) -> HandTracker:
        if self.hand is None or (self.hand.width, self.hand.height) != (width, height):
            self.hand = HandTracker(self.cfg, self.ga_cfg, width, height)
        return self.hand

    def process(self, frame: CameraFrame, head: tuple[float, float] | None = None) -> FrameResult:
        """One frame; ``head`` (azimuth, elevation) rad is where the head's servos say the camera looked."""
        image = np.ascontiguousarray(frame.image)
        h, w = image.shape[:2]
        t0 = time.perf_counter()
        person = self.human.update(image, head)
        t1 = time.perf_counter()
        tracked = self._tracker_for(w, h).track(image, person, self.human.foreground, self.human.person_mask)
        t2 = time.perf_counter()
        human = HumanObservation(frame=frame.frame, stamp=frame.stamp, detected=person is not None,
                                 bbox=person.bbox if person else None,
                                 centroid=person.centroid if person else None)
        hand = HandSample(frame=frame.frame, stamp=frame.stamp, found=tracked.found,
                               u=round(tracked.u, 3) if tracked.found else None,
                               v=round(tracked.v, 3) if tracked.found else None,
                               score=round(float(tracked.score), 4), width=w, height=h)
        stage_ms = {"human": (t1 - t0) * 1e3, "hand": (t2 - t1) * 1e3, "total": (t2 - t0) * 1e3}
        return FrameResult(human, hand, stage_ms, person, tracked)
