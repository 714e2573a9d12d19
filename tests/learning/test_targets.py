"""Hand path in the image -> SSGA-2 targets: resampling, mirror mapping, reachability."""
import numpy as np
import pytest

from common.config.learning import Ssga2Config
from motion_cpu.planning.targets import TargetError, image_path_to_targets, plane_center_m, resample
from motion_cpu.planning.ssga2 import plan


def test_resample_is_even_by_arc_length():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 3.0]])  # length 4
    pts = resample(path, 5)
    assert np.allclose(pts, [[0, 0], [1, 0], [1, 1], [1, 2], [1, 3]])
    assert np.allclose(resample(np.array([[2.0, 2.0], [2.0, 2.0]]), 3), 2.0)
    with pytest.raises(TargetError):
        resample(np.array([[np.nan, 0.0]]), 3)


@pytest.mark.parametrize("arm", ["right", "left"])
def test_mirror_mapping(arm):
    cfg = Ssga2Config(target_mapping="square")  # the fixed square of earlier versions
    centre = plane_center_m(arm, cfg)
    # Image centre -> plane centre; image left (u small) -> robot's left (+y); image top -> up.
    t = image_path_to_targets(np.array([[160.0, 60.0], [80.0, 60.0], [0.0, 60.0]]), arm, 3, config=cfg)
    assert np.allclose(t[1], centre)
    assert np.allclose(t[:, 0], cfg.target_plane_x_m) and np.allclose(t[:, 2], centre[2])
    # The image's larger side spans the region; image left is the robot's +y.
    assert np.allclose(t[:, 1] - centre[1], [-cfg.target_half_size_m, 0.0, cfg.target_half_size_m])
    t = image_path_to_targets(np.array([[80.0, 0.0], [80.0, 120.0]]), arm, 2, config=cfg)
    assert np.allclose(t[:, 2] - centre[2], [0.09, -0.09])  # 60 px of 160 px -> 0.75 x half size, up first


@pytest.mark.parametrize("arm", ["right", "left"])
def test_reach_mapping_sizes_gestures_against_the_arm(arm):
    # The default mapping: a gesture centred in the arm's reachable region, sized against it.
    from motion_cpu.planning import reach

    cfg = Ssga2Config()
    region = reach.region(arm, cfg.target_plane_x_m)
    y0, y1, z0, z1 = region.extent_m()
    assert 0.45 < y1 - y0 < 0.65 and 0.5 < z1 - z0 < 0.7  # the hand reaches about 55 x 63 cm
    # A circle across a third of the image's width, drawn off-centre in the image.
    th = np.linspace(0.0, 2.0 * np.pi, 60)
    circle = np.stack([40.0 + 160.0 / 6.0 * np.cos(th), 40.0 + 160.0 / 6.0 * np.sin(th)], axis=-1)
    t = image_path_to_targets(circle, arm, 60, config=cfg)
    assert t[:, 1].max() - t[:, 1].min() >= 0.20 and t[:, 2].max() - t[:, 2].min() >= 0.20
    assert np.all(region.inside(t[:, 1], t[:, 2], cfg.reach_margin_m))
    # Still a mirror image: the image's leftmost point is the robot's leftmost (+y), the top is up.
    pts = resample(circle, 60)
    assert np.allclose(t[:, 1] - t[:, 1].mean(), -(pts[:, 0] - pts[:, 0].mean()) * np.ptp(t[:, 1]) / np.ptp(pts[:, 0]))
    assert np.allclose(t[:, 2] - t[:, 2].mean(), -(pts[:, 1] - pts[:, 1].mean()) * np.ptp(t[:, 2]) / np.ptp(pts[:, 1]))
    # A path around the whole image is scaled down into the region, and uses most of it.
    border = np.array([[0, 0], [160, 0], [160, 120], [0, 120], [0, 0]], float)
    t = image_path_to_targets(border, arm, 80, config=cfg)
    assert np.all(region.inside(t[:, 1], t[:, 2], cfg.reach_margin_m))
    m0, m1, n0, n1 = region.extent_m(cfg.reach_margin_m)
    assert max((t[:, 1].max() - t[:, 1].min()) / (m1 - m0), (t[:, 2].max() - t[:, 2].min()) / (n1 - n0)) > 0.8
    # Twice the reach gain, twice the size where it fits (with no size floor).
    small = circle * 0.3 + 50.0
    a = image_path_to_targets(small, arm, 60, config=Ssga2Config(min_size_cm=0.0))
    b = image_path_to_targets(small, arm, 60, config=Ssga2Config(reach_gain=2 * cfg.reach_gain, min_size_cm=0.0))
    assert np.ptp(b[:, 1]) == pytest.approx(2.0 * np.ptp(a[:, 1]), rel=1e-6)
    # With the floor, a gesture small in the image (a person far away) is drawn min_size_cm across.
    assert 100.0 * np.ptp(a[:, 1]) < 10.0
    floored = image_path_to_targets(small, arm, 60, config=cfg)
    assert 100.0 * max(np.ptp(floored[:, 1]), np.ptp(floored[:, 2])) == pytest.approx(cfg.min_size_cm, rel=0.03)


@pytest.mark.parametrize("arm", ["right", "left"])
def test_whole_image_maps_to_reachable_targets(arm):
    # A path through the image's corners and edge midpoints; the planner must reach every point.
    corners = np.array([[0, 0], [80, 0], [160, 0], [160, 60], [160, 120], [80, 120], [0, 120], [0, 60]], float)
    targets = image_path_to_targets(corners, arm, 8)
    res = plan(targets, arm, seed=1, evaluations=20000)
    assert np.max(res.errors_m) < 2e-3


def _timed(path_xy, rate_hz=30.0):
    from evaluation.synthetic_gestures import plane_to_image
    uv = plane_to_image(np.asarray(path_xy, dtype=float))
    return uv, np.arange(len(uv)) / rate_hz


def test_gesture_points_are_timed_like_the_demonstration():
    from motion_cpu.planning.targets import gesture_points
    from sim.gesture_library import generate

    uv, t = _timed(generate("wave"))
    t = t + 12.5  # timestamps need not start at zero
    pts, times = gesture_points(uv, t)
    assert times[0] == 0.0 and times[-1] == pytest.approx(t[-1] - t[0]) and np.all(np.diff(times) > 0)
    # Each point is where the hand was at its time.
    for p, s in zip(pts, times):
        assert np.allclose(p, [np.interp(s, t - t[0], uv[:, k]) for k in range(2)], atol=1e-9)
    # Both ends and every reversal of the wave are kept (its turning points).
    du = np.diff(uv[:, 0])
    turns = [0, len(uv) - 1] + [i + 1 for i in range(len(du) - 1) if du[i] * du[i + 1] < 0]
    assert len(turns) == 6
    for turn in turns:
        assert np.min(np.linalg.norm(pts - uv[turn], axis=1)) < 1e-9


def test_a_stroke_out_and_back_keeps_its_far_end():
    # Down and back up a vertical line, ending a little below the start: the line through the two
    # ends runs along the stroke, so the turning point lies on it. Measured against the chord as a
    # segment, the far end is 1.7 units away and must be kept (the robot's up-down reached short).
    from motion_cpu.planning.targets import gesture_points

    y = np.concatenate([np.linspace(0.9, -0.9, 40), np.linspace(-0.9, 0.8, 40)[1:]])
    uv, t = _timed(np.stack([np.zeros_like(y), y], axis=-1))
    pts, _ = gesture_points(uv, t)
    bottom = uv[np.argmax(uv[:, 1])]
    assert np.min(np.linalg.norm(pts - bottom, axis=1)) < 1e-9


def test_the_number_of_points_follows_the_path_within_the_budget():
    from motion_cpu.planning.targets import gesture_points

    cfg = Ssga2Config()
    line = np.stack([np.linspace(-0.8, 0.8, 60), np.zeros(60)], axis=-1)
    zigzag = np.stack([np.linspace(-0.8, 0.8, 120), 0.5 * np.sign(np.sin(np.linspace(0, 10 * np.pi, 120)))], axis=-1)
    n_line = len(gesture_points(*_timed(line), cfg)[0])
    n_zigzag = len(gesture_points(*_timed(zigzag), cfg)[0])
    assert n_line == cfg.intermediate_points
    assert cfg.intermediate_points < n_zigzag <= cfg.max_points
    tight = Ssga2Config(max_points=12)
    assert cfg.intermediate_points <= len(gesture_points(*_timed(zigzag), tight)[0]) <= 12


def test_a_pause_keeps_its_time():
    # The hand rests for 1 s in the middle of a straight stroke: the points keep the pause.
    from motion_cpu.planning.targets import gesture_points

    xs = np.concatenate([np.linspace(-0.8, 0.0, 30), np.zeros(30), np.linspace(0.0, 0.8, 30)])
    uv, t = _timed(np.stack([xs, np.zeros_like(xs)], axis=-1))
    pts, times = gesture_points(uv, t)
    at_rest = np.abs(pts[:, 0] - 80.0) < 1e-9
    assert times[at_rest].max() - times[at_rest].min() > 0.9


def test_gesture_points_reject_bad_input():
    from motion_cpu.planning.targets import gesture_points

    uv, t = _timed(np.zeros((5, 2)) + [0.1, 0.2])
    with pytest.raises(TargetError):
        gesture_points(uv, t[::-1])
    with pytest.raises(TargetError):
        gesture_points(uv[:1], t[:1])
