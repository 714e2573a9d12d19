"""Debug overlay frames (off by default): the person's box, the search region and the glove, on the camera image."""
from __future__ import annotations

import cv2
import numpy as np

from common.messages import CameraFrame
from sensing_cpu.pipeline import FrameResult


def draw(frame: CameraFrame, result: FrameResult) -> CameraFrame:
    """A copy of the frame with the person (green), search region (yellow) and glove (red, if found)."""
    img = np.array(frame.image, dtype=np.uint8, copy=True)
    if result.person is not None:
        x, y, w, h = (int(round(c)) for c in result.person.bbox)
        cv2.rectangle(img, (x, y), (x + w - 1, y + h - 1), (0, 255, 0), 1)
    tracked = result.tracked
    if tracked is not None and tracked.region is not None:
        x0, y0, x1, y1 = tracked.region
        cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), (255, 255, 0), 1)
    if result.hand.found:
        r = int(round(tracked.match.r)) if tracked is not None and tracked.match is not None else 4
        cv2.circle(img, (int(round(result.hand.u)), int(round(result.hand.v))), max(r, 2), (255, 0, 0), 1)
    return CameraFrame(frame.frame, frame.stamp, img)
