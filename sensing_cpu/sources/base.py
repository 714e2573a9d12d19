"""The camera-source abstraction: ``read(timeout_s)`` gives the next RGB frame, or None."""
from __future__ import annotations

import abc
import time
from dataclasses import dataclass
from typing import Any, Callable

import cv2
import numpy as np

from common.config.perception import SensingConfig
from common.errors import HubotError
from common.messages import CameraFrame


class SourceError(HubotError):
    """A camera source is missing, unreadable or failed."""


@dataclass
class SourceContext:
    """What a source may need besides its spec: the sensing config, a Zenoh session and key."""

    sensing: SensingConfig
    session: Any = None
    key: str = ""
    inbox: Any = None


class CameraSource(abc.ABC):
    """One camera. Frames are RGB uint8 (h, w, 3); frame numbers count from 0."""

    spec: str = ""

    def __init__(self, ctx: SourceContext) -> None:
        self.ctx = ctx
        self.size = (ctx.sensing.frame_width, ctx.sensing.frame_height)
        self.drops = 0
        self.ended = False
        self.last_frame_s = time.monotonic()
        #: When the frame ``read`` returned last came in (monotonic s): where a moving head looked is
        #: looked up at this moment, not when the frame is processed (``_next`` may set it earlier).
        self.arrived_s = self.last_frame_s
        self._arrived_s: float | None = None

    @abc.abstractmethod
    def _next(self, timeout_s: float) -> CameraFrame | None:
        """The next frame, or None after ``timeout_s`` (or at the end of a file: set ``ended``)."""

    def read(self, timeout_s: float) -> CameraFrame | None:
        """The next frame, resized to the configured size when one is set."""
        frame = self._next(timeout_s)
        if frame is None:
            return None
        self.last_frame_s = time.monotonic()
        self.arrived_s, self._arrived_s = (self._arrived_s or self.last_frame_s), None
        if self.size[0] and frame.image.shape[1::-1] != self.size:
            frame = CameraFrame(frame.frame, frame.stamp, cv2.resize(frame.image, self.size, interpolation=cv2.INTER_AREA))
        return frame

    def delivering(self, now_s: float | None = None) -> bool:
        """False once no frame came for ``camera_timeout_s``."""
        now_s = time.monotonic() if now_s is None else now_s
        return not self.ended and now_s - self.last_frame_s < self.ctx.sensing.camera_timeout_s

    def describe(self) -> dict[str, Any]:
        return {"spec": self.spec, "drops": self.drops, "ended": self.ended}

    def close(self) -> None:
        """Release the camera (idempotent)."""

    def __enter__(self) -> "CameraSource":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


SourceFactory = Callable[[str, SourceContext], CameraSource]
_REGISTRY: dict[str, SourceFactory] = {}


def register(kind: str) -> Callable[[SourceFactory], SourceFactory]:
    """Decorator: make ``kind`` (the part before ':') open with this factory(argument, ctx)."""
    def deco(factory: SourceFactory) -> SourceFactory:
        _REGISTRY[kind] = factory
        return factory
    return deco


def open_source(spec: str, ctx: SourceContext) -> CameraSource:
    """Open ``sim``, ``file:PATH`` or ``device:N``; raise SourceError with one clear line on failure."""
    kind, _, arg = spec.partition(":")
    factory = _REGISTRY.get(kind)
    if factory is None:
        raise SourceError(f"camera {spec!r}: unknown kind {kind!r}; kinds are: {', '.join(sorted(_REGISTRY))}")
    source = factory(arg, ctx)
    source.spec = spec
    return source


def bgr_to_rgb(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
