"""Fidelity measure: Procrustes shape (rotation and scale, no reflection) and timing along the path."""
import numpy as np
import pytest

from evaluation.fidelity import FidelityError, compare_paths, procrustes


def _circle_uv(n=90, clockwise=True):
    """A circle in image pixels (u right, v down), clockwise as the camera sees it."""
    a = np.linspace(0.0, 2 * np.pi, n)
    sign = 1.0 if clockwise else -1.0
    return np.stack([80 + 30 * np.sin(sign * a), 60 - 30 * np.cos(a)], axis=-1)


def _robot_from_uv(uv, scale_m_px=0.0015, x_m=0.22):
    """The reproduction a perfect robot makes: image left -> robot +y, image up -> +z (a mirror image)."""
    return np.stack([np.full(len(uv), x_m), 0.1 - scale_m_px * (uv[:, 0] - 80), 0.6 - scale_m_px * (uv[:, 1] - 60)],
                    axis=-1)


def _l_shape(n=60):
    """A chiral open path: down, then right (its mirror image is a different shape)."""
    down = np.stack([np.full(n // 2, 40.0), np.linspace(20, 100, n // 2)], axis=-1)
    right = np.stack([np.linspace(40, 70, n // 2), np.full(n // 2, 100.0)], axis=-1)
    return np.vstack([down, right[1:]])


def test_a_path_against_itself_scores_zero():
    uv = _circle_uv()
    t = np.arange(len(uv)) / 30.0
    res = compare_paths(uv, t, _robot_from_uv(uv), t, "right")
    assert res.disparity == pytest.approx(0.0, abs=1e-12)
    assert res.timing_error == pytest.approx(0.0, abs=1e-9)
    assert res.direction_kept and abs(res.rotation_deg) < 1e-6
    # Size, place and sampling do not matter: half the size, elsewhere, sampled at 100 Hz.
    t_fine = np.linspace(0.0, t[-1], 300)
    uv_fine = np.stack([np.interp(t_fine, t, uv[:, k]) for k in range(2)], axis=-1)
    res = compare_paths(uv, t, _robot_from_uv(uv_fine, scale_m_px=0.0007, x_m=0.3), t_fine, "left")
    assert res.disparity < 1e-4 and res.timing_error < 0.01


def test_a_reflected_path_does_not_score_zero():
    uv = _l_shape()
    t = np.arange(len(uv)) / 30.0
    mirrored_uv = uv * [-1, 1] + [160, 0]  # left-right flipped: what a robot that forgot the mirror does
    res = compare_paths(uv, t, _robot_from_uv(mirrored_uv), t, "right")
    assert res.disparity > 0.1
    # A clockwise circle reproduced counter-clockwise: no rotation maps one onto the other.
    cw = _circle_uv(clockwise=True)
    ccw = _circle_uv(clockwise=False)
    tc = np.arange(len(cw)) / 30.0
    assert compare_paths(cw, tc, _robot_from_uv(ccw), tc, "right").disparity > 0.5
    # Procrustes itself refuses reflections (scipy's allows them).
    assert procrustes(uv, uv * [-1, 1])[0] > 0.1


def test_a_path_played_backwards_or_upside_down_loses_direction():
    uv = _l_shape()
    t = np.arange(len(uv)) / 30.0
    turned = (uv - uv.mean(axis=0)) * -1 + uv.mean(axis=0)  # rotated by 180 deg: same shape, wrong way
    res = compare_paths(uv, t, _robot_from_uv(turned), t, "right")
    assert res.disparity < 1e-9 and not res.direction_kept


def test_a_time_warped_copy_has_a_timing_error():
    uv = _circle_uv(n=121)
    t = np.linspace(0.0, 3.0, len(uv))
    # Same path, same duration, but the robot first lags then catches up.
    warped = t + 0.3 * np.sin(np.pi * t / 3.0)
    res = compare_paths(uv, t, _robot_from_uv(uv), warped, "right")
    assert res.disparity == pytest.approx(0.0, abs=1e-9)
    assert res.timing_error == pytest.approx(0.3 / 3.0, rel=0.05)
    assert res.duration_ratio == pytest.approx(1.0)
    # A robot that plays the whole gesture 20 % slower ends 20 % of the duration late.
    assert compare_paths(uv, t, _robot_from_uv(uv), 1.2 * t, "right").timing_error == pytest.approx(0.2, rel=0.01)


def test_bad_input_is_refused():
    uv = _circle_uv()
    t = np.arange(len(uv)) / 30.0
    with pytest.raises(FidelityError):
        compare_paths(uv[:, :1], t, _robot_from_uv(uv), t, "right")
    with pytest.raises(FidelityError):
        compare_paths(uv, t[::-1], _robot_from_uv(uv), t, "right")
    with pytest.raises(FidelityError):
        compare_paths(np.full((5, 2), 50.0), t[:5], _robot_from_uv(uv), t, "right")
    with pytest.raises(FidelityError):
        compare_paths(uv, t, _robot_from_uv(uv), t, "middle")
