"""The head during gestures: it follows the person between gestures and keeps still during one.

A head that turns while the person draws would add its own motion to the hand's path in the
image (what the FSNN and SSGA-2 learn from). So while the segmenter is cutting a gesture, or
the robot is planning or playing one, the head holds its last target; between gestures it
follows the head servo again.
"""
from __future__ import annotations

import threading
from typing import Callable, Mapping


class SteadyHead:
    """A head-channel request: the servo's target, frozen while ``busy()`` is true."""

    def __init__(self, follow: Callable[[float], Mapping[str, float]], busy: Callable[[], bool]) -> None:
        self._follow, self._busy = follow, busy
        self._lock = threading.Lock()
        self._held: dict[str, float] | None = None
        self.frozen_cycles = 0

    def __call__(self, now_s: float) -> dict[str, float]:
        with self._lock:
            if self._busy() and self._held is not None:
                self.frozen_cycles += 1
                return dict(self._held)
        target = dict(self._follow(now_s))
        with self._lock:
            self._held = target
        return target
