"""``sim``: camera frames from the simulation over Zenoh (hubot/sim/camera); keeps only the newest."""
from __future__ import annotations

import threading
import time

from common.messages import CameraFrame
from sensing_cpu.sources.base import CameraSource, SourceContext, SourceError, register


class ZenohFrameSource(CameraSource):
    """Subscribes to camera frames; a frame not yet read when the next one arrives counts as a drop."""

    def __init__(self, ctx: SourceContext) -> None:
        super().__init__(ctx)
        if ctx.session is None or ctx.inbox is None:
            raise SourceError("camera 'sim' needs a Zenoh session")
        self._cond = threading.Condition()
        self._latest: tuple[CameraFrame, float] | None = None  # the newest frame and when it came in
        self.received = 0
        self._sub = ctx.inbox.subscribe(ctx.session, ctx.key, CameraFrame.decode, self._on_frame)

    def _on_frame(self, frame: CameraFrame) -> None:
        arrived = time.monotonic()
        with self._cond:
            if self._latest is not None:
                self.drops += 1
            self._latest = (frame, arrived)
            self.received += 1
            self._cond.notify()

    def _next(self, timeout_s: float) -> CameraFrame | None:
        with self._cond:
            if self._latest is None:
                self._cond.wait(timeout_s)
            latest, self._latest = self._latest, None
        if latest is None:
            return None
        frame, self._arrived_s = latest
        return frame

    def describe(self) -> dict:
        return super().describe() | {"received": self.received}

    def close(self) -> None:
        if self._sub is not None:
            self._sub.undeclare()
            self._sub = None


@register("sim")
def _open_sim(arg: str, ctx: SourceContext) -> CameraSource:
    return ZenohFrameSource(ctx)
