"""The optional props of rendered scenes: camera noise and a blue ball that follows the glove."""
import numpy as np
import pytest

from common.config import load_config
from sim.frames import render_sequence


def test_camera_noise_is_seeded_by_frame_and_has_its_spread():
    cfg = load_config().sim
    clean = [img for _, img, _ in render_sequence(cfg, 3)]
    noisy = [img for _, img, _ in render_sequence(cfg, 3, noise_std=10.0)]
    again = [img for _, img, _ in render_sequence(cfg, 3, noise_std=10.0)]
    assert all(np.array_equal(a, b) for a, b in zip(noisy, again))
    diff = np.concatenate([(n.astype(float) - c).ravel() for n, c in zip(noisy, clean)])
    assert 8.0 < diff.std() < 10.5  # clipping at 0 and 255 trims it a little
    with pytest.raises(ValueError, match="noise_std"):
        next(render_sequence(cfg, 1, noise_std=-1.0))


def test_the_follower_ball_traces_the_glove_half_a_second_behind():
    frames = [t for _, _, t in render_sequence(load_config().sim, 150, blue_follower=True)]
    gaps = []
    for k in range(90, 150):  # after its entry (2 s)
        ball, glove_before = frames[k]["blue_object"], frames[k - 15]["glove"]
        if ball["in_view"] and glove_before and glove_before.get("visible"):
            gaps.append(np.hypot(ball["u"] - glove_before["u"], ball["v"] - glove_before["v"]))
    assert len(gaps) > 30
    # 0.11 m beside where the glove was 0.5 s before: about a glove and a half across in the image.
    assert 5.0 < np.median(gaps) < 25.0
