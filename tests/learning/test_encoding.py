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
