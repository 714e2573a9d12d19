"""``mcap:PATH``: camera frames straight from a recorded session (``hubot record``), no Zenoh needed.

Reads the ``foxglove.CompressedImage`` channel of the camera key (``<prefix>/sim/camera``: the
``/camera`` topic since recording version 2, Protobuf; the key's own topic, JSON, before),
at the recorded pace when ``sensing.realtime`` is on, else as fast as it decodes; ends at
the last frame. Frame numbers and stamps are the recorded ones.
"""
from __future__ import annotations

import base64
import json
import logging
import time
from pathlib import Path

import cv2
import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader

import zstandard

from common.errors import MessageError
from common.messages import CameraFrame, compressed_image
from sensing_cpu.sources.base import CameraSource, SourceContext, SourceError, bgr_to_rgb, register

log = logging.getLogger(__name__)
MAGIC = b"\x89MCAP0\r\n"


class McapCameraSource(CameraSource):
    """Plays the camera channel of an MCAP recording."""

    def __init__(self, path: str, ctx: SourceContext) -> None:
        super().__init__(ctx)
        self.path = Path(path).expanduser()
        spec = f"camera 'mcap:{path}'"
        if self.path.is_dir():
            raise SourceError(f"{spec}: is a directory, not an MCAP file")
        if not self.path.is_file():
            raise SourceError(f"{spec}: no such file")
        size = self.path.stat().st_size
        with self.path.open("rb") as fh:
            if fh.read(len(MAGIC)) != MAGIC:
                raise SourceError(f"{spec}: not an MCAP file")
            fh.seek(max(0, size - len(MAGIC)))
            if size < 2 * len(MAGIC) or fh.read(len(MAGIC)) != MAGIC:
                raise SourceError(f"{spec}: truncated MCAP (no end marker): the recording was cut off")
        self._fh = self.path.open("rb")
        try:
            reader = make_reader(self._fh)
            topics = [c.topic for c in reader.get_summary().channels.values()
                      if c.metadata.get("hubot_key", c.topic).endswith("/sim/camera")] if reader.get_summary() else []
        except (McapError, ValueError) as err:
            self._fh.close()
            raise SourceError(f"{spec}: damaged MCAP ({err})") from None
        if not topics:
            self._fh.close()
            raise SourceError(f"{spec}: the recording has no camera channel (…/sim/camera)")
        self._messages = reader.iter_messages(topics=topics[:1], log_time_order=True)
        self.frames_read = 0
        self._t0_ns: int | None = None
        self._wall0 = 0.0

    def _next(self, timeout_s: float) -> CameraFrame | None:
        if self.ended:
            return None
        try:
            _, _, message = next(self._messages)
        except StopIteration:
            self.ended = True
            log.info("end of recording after %d frames", self.frames_read)
            return None
        except (McapError, ValueError, EOFError, zstandard.ZstdError) as err:
            self.ended = True
            log.error("recording %s is damaged after %d frames: %s", self.path, self.frames_read, err)
            return None
        if self.ctx.sensing.realtime:
            if self._t0_ns is None:
                self._t0_ns, self._wall0 = message.log_time, time.monotonic()
            delay = self._wall0 + (message.log_time - self._t0_ns) / 1e9 - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        if not message.data.startswith(b"{"):  # recording version 2: Protobuf, the exact frame header inside
            try:
                frame = compressed_image.decode(message.data)
            except MessageError:
                self.drops += 1
                return None
            self.frames_read += 1
            return frame
        msg = json.loads(message.data)
        bgr = cv2.imdecode(np.frombuffer(base64.b64decode(msg["data"]), dtype=np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            self.drops += 1
            return None
        self.frames_read += 1
        stamp = msg.get("hubot_stamp", msg["timestamp"]["sec"] + msg["timestamp"]["nsec"] * 1e-9)
        return CameraFrame(int(msg.get("hubot_frame", self.frames_read - 1)), float(stamp), bgr_to_rgb(bgr))

    def describe(self) -> dict:
        return super().describe() | {"frames_read": self.frames_read}

    def close(self) -> None:
        self._fh.close()


@register("mcap")
def _open_mcap(arg: str, ctx: SourceContext) -> CameraSource:
    if not arg:
        raise SourceError("camera 'mcap:': needs a path, e.g. mcap:session.mcap")
    return McapCameraSource(arg, ctx)
