"""``file:PATH`` (any video OpenCV reads) and ``device:N`` (a V4L2 camera), both through cv2.VideoCapture."""
from __future__ import annotations

import logging
import time
from pathlib import Path

import cv2

from common.messages import CameraFrame
from sensing_cpu.sources.base import CameraSource, SourceContext, SourceError, bgr_to_rgb, register

log = logging.getLogger(__name__)


class VideoFileSource(CameraSource):
    """Plays a file at its own frame rate (``realtime``) or as fast as it decodes; ends at the last frame."""

    def __init__(self, path: str, ctx: SourceContext) -> None:
        super().__init__(ctx)
        p = Path(path).expanduser()
        if not p.is_file():
            raise SourceError(f"camera 'file:{path}': no such file")
        self.cap = cv2.VideoCapture(str(p))
        if not self.cap.isOpened():
            raise SourceError(f"camera 'file:{path}': OpenCV cannot read this file as video")
        fps = self.cap.get(cv2.CAP_PROP_FPS)
        self.fps = fps if fps and 0 < fps < 1000 else 30.0
        self.frame_no = 0
        self.t0 = time.monotonic()

    def _next(self, timeout_s: float) -> CameraFrame | None:
        if self.ended:
            return None
        ok, image = self.cap.read()
        if not ok or image is None:
            self.ended = True
            log.info("end of video file after %d frames", self.frame_no)
            return None
        if self.ctx.sensing.realtime:
            delay = self.t0 + self.frame_no / self.fps - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        frame = CameraFrame(self.frame_no, time.time(), bgr_to_rgb(image))
        self.frame_no += 1
        return frame

    def describe(self) -> dict:
        return super().describe() | {"fps": self.fps, "frames_read": self.frame_no}

    def close(self) -> None:
        self.cap.release()


class VideoDeviceSource(CameraSource):
    """A V4L2 camera; read failures are counted and the camera reported not delivering, never raised."""

    def __init__(self, index: int, ctx: SourceContext) -> None:
        super().__init__(ctx)
        self.cap = cv2.VideoCapture(index, cv2.CAP_V4L2)
        if not self.cap.isOpened():
            self.cap.release()
            raise SourceError(f"camera 'device:{index}': cannot open /dev/video{index}")
        if self.size[0]:
            self.cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.size[0])
            self.cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.size[1])
        self.frame_no = 0
        self.failures = 0

    def _next(self, timeout_s: float) -> CameraFrame | None:
        ok, image = self.cap.read()
        if not ok or image is None:
            self.failures += 1
            time.sleep(min(timeout_s, 0.05))  # a dead device returns at once: do not spin
            return None
        frame = CameraFrame(self.frame_no, time.time(), bgr_to_rgb(image))
        self.frame_no += 1
        return frame

    def describe(self) -> dict:
        return super().describe() | {"read_failures": self.failures}

    def close(self) -> None:
        self.cap.release()


@register("file")
def _open_file(arg: str, ctx: SourceContext) -> CameraSource:
    return VideoFileSource(arg, ctx)


@register("device")
def _open_device(arg: str, ctx: SourceContext) -> CameraSource:
    if not arg.isdigit():
        raise SourceError(f"camera 'device:{arg}': needs a camera number, e.g. device:0")
    return VideoDeviceSource(int(arg), ctx)
