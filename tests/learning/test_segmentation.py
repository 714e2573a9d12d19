"""Gesture segmentation from hand observations."""
import numpy as np

from common.config.learning import SegmentationConfig
from common.messages import HandSample
from motion_cpu.behaviour.segmentation import GestureSegmenter
from evaluation.synthetic_gestures import gesture_dataset

RATE_HZ = 30.0


class Stream:
    """Builds observations at 30 Hz and collects what the segmenter emits."""

    def __init__(self, seg: GestureSegmenter, seed: int = 0):
        self.seg, self.rng, self.frame, self.gestures = seg, np.random.default_rng(seed), 0, []

    def feed(self, uv=None, noise_px: float = 1.0):
        self.frame += 1
        t = self.frame / RATE_HZ
        if uv is None:
            obs = HandSample(self.frame, t, False)
        else:
            u, v = np.asarray(uv) + self.rng.normal(0.0, noise_px, 2)
            obs = HandSample(self.frame, t, True, float(u), float(v))
        g = self.seg.feed(obs)
        if g is not None:
            self.gestures.append(g)

    def rest(self, uv, seconds: float):
        for _ in range(int(seconds * RATE_HZ)):
            self.feed(uv)


def test_each_library_gesture_is_one_segment_between_rests():
    paths, labels = gesture_dataset(2, seed=3)
    s = Stream(GestureSegmenter())
    for path in paths:
        s.rest(path[0], 1.0)
        for uv in path:
            s.feed(uv)
        s.rest(path[-1], 1.0)
        for _ in range(10):
            s.feed(None)  # the hand leaves view, then reappears at the next start
    assert len(s.gestures) == len(paths)
    for g, path in zip(s.gestures, paths):
        assert abs(g.duration_s - (len(path) - 1) / RATE_HZ) < 0.5
        assert np.all(np.diff(g.timestamps_s) > 0)


def test_leaving_view_ends_a_gesture():
    s = Stream(GestureSegmenter(SegmentationConfig(rest_s=0.3)))
    s.rest([20, 60], 0.5)
    for i in range(40):
        s.feed([20 + 3 * i, 60])  # 90 px/s to the right
    assert not s.gestures and s.seg.active
    for _ in range(12):
        s.feed(None)
    assert len(s.gestures) == 1
    assert s.gestures[0].path_uv[-1, 0] > 120


def test_short_small_and_noise_are_not_gestures():
    s = Stream(GestureSegmenter())
    s.rest([80, 60], 3.0)  # pixel noise only
    for i in range(8):  # a quick flick: 0.27 s
        s.feed([80 + 6 * i, 60])
    s.rest([128, 60], 1.0)
    for i in range(60):  # slow 2 px drift: too small (and slow)
        s.feed([128 + 0.03 * i, 60])
    s.rest([130, 60], 1.0)
    assert s.gestures == []
    assert s.seg.stats.too_short >= 1


def test_long_motion_is_cut_at_max_duration():
    cfg = SegmentationConfig(max_duration_s=2.0)
    s = Stream(GestureSegmenter(cfg))
    s.rest([80, 60], 0.5)
    for i in range(int(5 * RATE_HZ)):
        a = i / RATE_HZ * 3.0
        s.feed([80 + 30 * np.cos(a), 60 + 30 * np.sin(a)])
    assert len(s.gestures) >= 2
    assert all(g.duration_s <= 2.0 + 1e-9 for g in s.gestures)


def test_out_of_order_observation_is_ignored():
    seg = GestureSegmenter()
    assert seg.feed(HandSample(2, 1.0, True, 10, 10)) is None
    assert seg.feed(HandSample(1, 0.5, True, 90, 10)) is None
    assert seg.stats.out_of_order == 1


def test_a_restarted_source_starts_a_new_stream():
    """Time jumping far back (a restarted sim or file) drops the partial gesture and segments on."""
    paths, _ = gesture_dataset(1, seed=4)
    s = Stream(GestureSegmenter())
    s.rest(paths[0][0], 1.0)
    for uv in paths[0][: len(paths[0]) // 2]:  # half a gesture, then the source restarts at t = 0
        s.feed(uv)
    s.frame = 0
    s.rest(paths[1][0], 1.0)
    for uv in paths[1]:
        s.feed(uv)
    s.rest(paths[1][-1], 1.0)
    assert s.seg.stats.restarts == 1 and s.seg.stats.out_of_order == 0
    assert len(s.gestures) == 1 and s.gestures[0].first_frame >= 1


def test_a_stream_joined_mid_gesture_waits_for_a_rest_before_cutting_one():
    paths, _ = gesture_dataset(1, seed=5)
    path = paths[0]
    s = Stream(GestureSegmenter())
    half = len(path) // 2
    for uv in path[half:]:
        s.feed(uv)  # the segmenter joins while the hand is halfway through a gesture
    s.rest(path[-1], 1.0)
    assert s.gestures == [] and s.seg.stats.joined_mid_motion == 1
    s.rest(path[0], 1.0)
    for uv in path:
        s.feed(uv)
    s.rest(path[-1], 1.0)
    assert len(s.gestures) == 1
    assert abs(s.gestures[0].duration_s - (len(path) - 1) / RATE_HZ) < 0.5


def test_a_dropout_of_a_frame_mid_gesture_does_not_arm_a_joined_stream():
    paths, _ = gesture_dataset(1, seed=5)
    path = paths[0]
    s = Stream(GestureSegmenter())
    half = len(path) // 2
    for i, uv in enumerate(path[half:]):
        s.feed(None if i == 3 else uv)  # joined mid-gesture, and the tracker lost the glove for one frame
    s.rest(path[-1], 1.0)
    assert s.gestures == []
