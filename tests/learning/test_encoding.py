"""Gesture encoding: normalisation, direction, start-phase invariance."""
import numpy as np
import pytest

from motion_cpu.learning.encoding import encode_gesture, encoding_length, normalise_path, transition_flow
from motion_cpu.learning.fsnn import Fsnn, FsnnError


def circle(n=75, radius=25.0, centre=(80.0, 60.0), clockwise=True, phase=0.0):
    a = phase + 2 * np.pi * np.arange(n) / n * (1 if clockwise else -1)
    return np.stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)], axis=-1)


def test_normalise_removes_place_and_size():
    a = normalise_path(circle(radius=10, centre=(30, 30)))
    b = normalise_path(circle(radius=40, centre=(100, 70)))
    assert np.allclose(a, b)
    assert np.allclose(a.mean(axis=0), [80, 60])
    assert np.max(np.abs(a - [80, 60])) == pytest.approx(0.4 * 120)
    with pytest.raises(FsnnError):
        normalise_path(np.zeros((1, 2)))


def test_flow_by_hand():
    spikes = np.zeros((3, 3))
    spikes[0, 0] = spikes[1, 1] = spikes[2, 2] = 1.0  # 0 then 1 then 2
    f = transition_flow(spikes, decay=0.5)
    # Spike of 1 at t=1 sees trace e_0 = 1; spike of 2 at t=2 sees e_0 = 0.5, e_1 = 1.
    assert f[0, 1] == pytest.approx(1.0) and f[1, 2] == pytest.approx(1.0) and f[0, 2] == pytest.approx(0.5)
    assert np.allclose(f, -f.T)


def test_encoding_is_unit_length_and_tells_direction():
    net = Fsnn()
    cw = encode_gesture(circle(clockwise=True), net)
    ccw = encode_gesture(circle(clockwise=False), net)
    assert cw.shape == (encoding_length(5),) and np.linalg.norm(cw) == pytest.approx(1.0)
    n = 25
    # Same places visited: the count parts agree; the flows are opposite.
    assert np.allclose(cw[:n] / np.linalg.norm(cw[:n]), ccw[:n] / np.linalg.norm(ccw[:n]), atol=0.15)
    assert np.dot(cw[n:], ccw[n:]) < -0.5 * np.linalg.norm(cw[n:]) * np.linalg.norm(ccw[n:])


def test_encoding_hardly_depends_on_start_phase():
    net = Fsnn()
    base = encode_gesture(circle(phase=0.0), net)
    other = encode_gesture(circle(phase=2.0), net)
    reverse = encode_gesture(circle(clockwise=False, phase=2.0), net)
    assert np.linalg.norm(base - other) < 0.5 * np.linalg.norm(base - reverse)


# --- invariances on generated data (evaluation.synthetic_gestures) ----------------------------------

from dataclasses import replace  # noqa: E402

from common.config.learning import FsnnConfig, SomConfig  # noqa: E402
from evaluation.synthetic_gestures import DEV_SHAPES, HandVariation, library_shapes, vary  # noqa: E402
from motion_cpu.learning.encoding import resample_by_arc_length, smooth_path  # noqa: E402

SHAPES = {**library_shapes(), **DEV_SHAPES}
#: Only the speed profile and the duration vary; same size, place, start, no noise.
SPEED_ONLY = HandVariation(speed_profile=0.5, duration_s=(1.5, 3.0), size_px=(30.0, 30.0), offset_px=0.0,
                           start_point=False, noise_px=0.0, jitter=0.0)
STEADY = replace(SPEED_ONLY, speed_profile=0.0, duration_s=(2.0, 2.0))
NOVELTY = SomConfig().novelty_threshold


def _enc(shape, seed, variation):
    return encode_gesture(vary(shape, np.random.default_rng(seed), variation), Fsnn(), learn=False)


def test_resampling_spaces_points_evenly_whatever_the_speed():
    t = np.linspace(0.0, 1.0, 90) ** 2  # the hand speeds up along a straight line
    path = np.stack([20 + 100 * t, 30 + 50 * t], axis=-1)
    even = resample_by_arc_length(path, 40)
    steps = np.linalg.norm(np.diff(even, axis=0), axis=1)
    assert len(even) == 40 and np.allclose(steps, steps[0]) and np.allclose(even[[0, -1]], path[[0, -1]])
    assert np.allclose(resample_by_arc_length(np.full((5, 2), 7.0), 10), 7.0)  # a hand that never moved
    assert np.allclose(smooth_path(path, 1), path) and np.allclose(smooth_path(path, 5)[[0, -1]], path[[0, -1]], atol=3)


@pytest.mark.parametrize("name", ["circle_cw", "square", "figure_eight", "L", "S", "W", "D"])
def test_speed_profile_within_a_gesture_hardly_changes_the_encoding(name):
    base = _enc(SHAPES[name], 0, STEADY)
    worst = max(np.linalg.norm(_enc(SHAPES[name], seed, SPEED_ONLY) - base) for seed in range(1, 5))
    # The hand at 0.5x-1.5x along the path; fed frame by frame this reached 0.4-1.0.
    assert worst < 0.4 * NOVELTY, worst


@pytest.mark.parametrize("name", ["circle_cw", "square", "triangle", "D", "diamond_ccw"])
def test_start_point_on_closed_shapes_hardly_changes_the_encoding_but_direction_does(name):
    shape = SHAPES[name]
    assert shape[1], "a closed shape"
    base = _enc(shape, 0, STEADY)
    start = max(np.linalg.norm(_enc(shape, seed, replace(STEADY, start_point=True)) - base) for seed in range(1, 5))
    reverse = np.linalg.norm(_enc((shape[0][::-1].copy(), True), 0, STEADY) - base)
    assert start < 0.6 * NOVELTY, start
    assert reverse > NOVELTY and reverse > 3 * start, (reverse, start)  # the other direction is another gesture


def test_without_resampling_speed_profile_does_change_the_encoding():
    """The check above can fail: the same data fed frame by frame is far from speed-invariant."""
    frames = Fsnn(replace(FsnnConfig(), resample_points=0, smooth_frames=1, views_per_axis=1))
    shape = SHAPES["square"]
    base = encode_gesture(vary(shape, np.random.default_rng(0), STEADY), frames, learn=False)
    worst = max(np.linalg.norm(encode_gesture(vary(shape, np.random.default_rng(s), SPEED_ONLY), frames, learn=False)
                               - base) for s in range(1, 5))
    assert worst > NOVELTY
