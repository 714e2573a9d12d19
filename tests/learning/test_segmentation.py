"""Gesture segmentation from hand observations."""
import numpy as np

from common.config.learning import SegmentationConfig
from common.messages import HandSample
from motion_cpu.learning.segmentation import GestureSegmenter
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


def _candidates_and_gestures(s: Stream, steps):
    """Feed (uv or None) steps; the candidates taken after each step and the gestures, in order."""
    out = []
    for uv in steps:
        before = len(s.gestures)
        s.feed(uv)
        if len(s.gestures) > before:
            out.append(("gesture", s.gestures[-1]))
        candidate = s.seg.take_candidate()
        if candidate is not None:
            out.append(("candidate", candidate))
    return out


def test_the_candidate_once_the_hand_rests_is_the_gesture_that_then_ends():
    s = Stream(GestureSegmenter())
    s.rest([20, 60], 1.0)
    stroke = [[20 + 3 * i, 60] for i in range(40)]
    seen = _candidates_and_gestures(s, stroke + [stroke[-1]] * 20)
    assert [kind for kind, _ in seen] == ["candidate", "gesture"]  # once, before the gesture ends
    (_, candidate), (_, gesture) = seen
    assert candidate.first_frame == gesture.first_frame and candidate.last_frame == gesture.last_frame
    assert np.array_equal(candidate.path_uv, gesture.path_uv)
    assert np.array_equal(candidate.timestamps_s, gesture.timestamps_s)


def test_a_hand_that_moves_on_gives_a_new_candidate_and_the_gesture_is_the_last_one():
    s = Stream(GestureSegmenter(SegmentationConfig(rest_s=0.4)))
    s.rest([20, 60], 1.0)
    first = [[20 + 3 * i, 60] for i in range(30)]
    pause = [first[-1]] * 6                         # 0.2 s: short of rest_s
    second = [[first[-1][0], 60 + 3 * i] for i in range(30)]
    seen = _candidates_and_gestures(s, first + pause + second + [second[-1]] * 20)
    assert [kind for kind, _ in seen] == ["candidate", "candidate", "gesture"]
    early, late, gesture = (g for _, g in seen)
    assert early.last_frame < late.last_frame == gesture.last_frame
    assert np.array_equal(late.path_uv, gesture.path_uv)


def test_no_candidate_for_a_movement_too_short_to_be_a_gesture_or_while_the_hand_moves():
    s = Stream(GestureSegmenter())
    s.rest([20, 60], 1.0)
    assert _candidates_and_gestures(s, [[20 + 3 * i, 60] for i in range(40)]) == []  # still moving
    s2 = Stream(GestureSegmenter())
    s2.rest([20, 60], 1.0)
    assert _candidates_and_gestures(s2, [[20 + 4 * i, 60] for i in range(3)] + [[28, 60]] * 20) == []
