"""A gesture as the sensing CPU would report it: hand samples published on hubot/sensing/hand at the
camera's rate, followed by the hand out of view, so the motion CPU's segmenter closes the gesture.
Used by tests and benchmarks that drive the motion process without the camera pipeline."""
from __future__ import annotations

import time

import numpy as np
import zenoh

from common.config.learning import SegmentationConfig
from common.messages import HandSample
from motion_cpu.learning.segmentation import GestureSegmenter


def samples(path_uv: np.ndarray, duration_s: float, *, rate_hz: float = 30.0, rest_s: float = 1.0,
            hidden_before_s: float = 0.5, first_frame: int = 0, t0_s: float = 0.0) -> list[HandSample]:
    """``hidden_before_s`` with the hand out of view (a segmenter that joins a stream arms only after the
    hand rested or was out of view), the path drawn over ``duration_s`` (uniform in time), then ``rest_s``
    with the hand hidden."""
    lead = int(round(hidden_before_s * rate_hz))
    out = [HandSample(frame=first_frame + k, stamp=t0_s + k / rate_hz, found=False) for k in range(lead)]
    n = max(2, int(round(duration_s * rate_hz)))
    s = np.linspace(0.0, len(path_uv) - 1, n)
    idx = np.arange(len(path_uv))
    u, v = np.interp(s, idx, path_uv[:, 0]), np.interp(s, idx, path_uv[:, 1])
    out += [HandSample(frame=first_frame + k, stamp=t0_s + k / rate_hz, found=True, u=float(u[k - lead]),
                       v=float(v[k - lead]), score=1.0) for k in range(lead, lead + n)]
    for k in range(lead + n, lead + n + int(round(rest_s * rate_hz))):
        out.append(HandSample(frame=first_frame + k, stamp=t0_s + k / rate_hz, found=False))
    return out


def closing_index(stream: list[HandSample], cfg: SegmentationConfig) -> int:
    """Index of the sample at which the segmenter closes the gesture (the same segmenter motion runs)."""
    seg = GestureSegmenter(cfg)
    for i, sample in enumerate(stream):
        if seg.feed(sample) is not None:
            return i
    raise ValueError("the stream never closes a gesture")


def publish(session: zenoh.Session, key: str, stream: list[HandSample], rate_hz: float = 30.0,
            on_sample=None) -> None:
    """Publish the samples in real time (stamps re-based on the monotonic clock); ``on_sample(i, t)`` after each."""
    base = time.monotonic() - stream[0].stamp
    pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    try:
        for i, sample in enumerate(stream):
            due = base + sample.stamp
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)  # pacing a real-time stream, not waiting for a result
            sample.stamp = time.monotonic()
            pub.put(sample.encode())
            if on_sample is not None:
                on_sample(i, time.monotonic())
    finally:
        pub.undeclare()
