"""Throughput figures for hubot/sensing/state: frames, frame rate and per-stage time (moving averages)."""
from __future__ import annotations

import threading
import time


class StageTimer:
    """Exponential moving averages of stage times (ms) and of the frame rate, thread-safe to read."""

    def __init__(self, alpha: float = 0.1) -> None:
        self.alpha = alpha
        self.frames = 0
        self.fps = 0.0
        self.stage_ms: dict[str, float] = {}
        self._last_s: float | None = None
        self._lock = threading.Lock()

    def frame_done(self, stage_ms: dict[str, float], now_s: float | None = None) -> None:
        now_s = time.monotonic() if now_s is None else now_s
        with self._lock:
            self.frames += 1
            for k, ms in stage_ms.items():
                old = self.stage_ms.get(k)
                self.stage_ms[k] = ms if old is None else old + self.alpha * (ms - old)
            if self._last_s is not None and now_s > self._last_s:
                rate = 1.0 / (now_s - self._last_s)
                self.fps = rate if self.fps == 0.0 else self.fps + self.alpha * (rate - self.fps)
            self._last_s = now_s

    def snapshot(self) -> tuple[int, float, dict[str, float]]:
        with self._lock:
            return self.frames, round(self.fps, 2), {k: round(v, 4) for k, v in self.stage_ms.items()}
