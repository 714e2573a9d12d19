"""Is the person still there? What interaction and imitation ask before they give up on them.

A detection near the middle of the view (where the head keeps the person) counts when its box
moves - a box that never changes is a left-over of sensing's memory, not a person - and so
does the glove found (sensing finds it only on a person): a person who stands still and
draws keeps the robot's attention through their hand.
"""
from __future__ import annotations

import math
import threading

from common.messages import HandSample, HumanObservation

#: A detection whose centroid is this far (as a share of the image width) from the middle is someone else.
NEAR_MIDDLE_SHARE = 0.35
#: A box that moved less than this (px) since the last detection has not moved.
BOX_MOVE_PX = 0.5


class Presence:
    """The last time the person in front of the robot was seen, from human detections and the glove."""

    def __init__(self, image_size_px: tuple[int, int]) -> None:
        self.width_px, self.height_px = image_size_px
        self._lock = threading.Lock()
        self._last_s: float | None = None
        self._box: list[float] | None = None

    def reset(self, now_s: float) -> None:
        """Start a visit: the person was just seen (search centred them)."""
        with self._lock:
            self._last_s = now_s

    def human(self, obs: HumanObservation, now_s: float) -> None:
        if not obs.detected or obs.centroid is None:
            return
        du = obs.centroid[0] - self.width_px / 2.0
        dv = obs.centroid[1] - self.height_px / 2.0
        box = [float(x) for x in (obs.bbox or obs.centroid)]
        with self._lock:
            moved = self._box is None or any(abs(a - b) > BOX_MOVE_PX for a, b in zip(box, self._box))
            self._box = box
            if moved and math.hypot(du, dv) <= NEAR_MIDDLE_SHARE * self.width_px:
                self._last_s = now_s

    def hand(self, sample: HandSample, now_s: float) -> None:
        if sample.found:  # sensing finds the glove only on a person
            with self._lock:
                self._last_s = now_s

    def lost_for_s(self, now_s: float) -> float:
        with self._lock:
            return math.inf if self._last_s is None else max(0.0, now_s - self._last_s)
