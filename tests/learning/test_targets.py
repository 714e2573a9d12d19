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
    cfg = Ssga2Config()
    centre = plane_center_m(arm, cfg)
    # Image centre -> plane centre; image left (u small) -> robot's left (+y); image top -> up.
    t = image_path_to_targets(np.array([[160.0, 60.0], [80.0, 60.0], [0.0, 60.0]]), arm, 3)
    assert np.allclose(t[1], centre)
    assert np.allclose(t[:, 0], cfg.target_plane_x_m) and np.allclose(t[:, 2], centre[2])
    # The image's larger side spans the region; image left is the robot's +y.
    assert np.allclose(t[:, 1] - centre[1], [-cfg.target_half_size_m, 0.0, cfg.target_half_size_m])
    t = image_path_to_targets(np.array([[80.0, 0.0], [80.0, 120.0]]), arm, 2)
    assert np.allclose(t[:, 2] - centre[2], [0.09, -0.09])  # 60 px of 160 px -> 0.75 x half size, up first


@pytest.mark.parametrize("arm", ["right", "left"])
def test_whole_image_maps_to_reachable_targets(arm):
    # A path through the image's corners and edge midpoints; the planner must reach every point.
    corners = np.array([[0, 0], [80, 0], [160, 0], [160, 60], [160, 120], [80, 120], [0, 120], [0, 60]], float)
    targets = image_path_to_targets(corners, arm, 8)
    res = plan(targets, arm, seed=1, evaluations=20000)
    assert np.max(res.errors_m) < 2e-3
