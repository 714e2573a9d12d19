"""The simulated person: default scene unchanged, seeded entries on both sides and out of view, steps between
gestures, a delayed entry, and truth of where they show in the head camera (signs against the URDF)."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from common.config import load_config
from common.config.sim import GESTURE_NAMES
from common.errors import ConfigError
from sim.frames import render_sequence
from sim.script import Script

HALF_FOV_RAD = np.radians(30.0)


def sim_cfg(*overrides: str):
    return load_config(overrides=list(overrides)).sim


def test_default_scene_walks_in_from_the_right_and_stops_in_front():
    cfg = sim_cfg()
    script = Script(cfg)
    assert np.allclose(script.person_xy(0.0), [1.3, -2.2])
    assert script.walk_s == pytest.approx(2.2 / 0.8)
    assert np.allclose(script.person_xy(script.walk_s / 2), [1.3, -1.1])
    # Without steps the person stays on the spot through many gesture blocks.
    for t in np.arange(script.walk_s, 120.0, 0.5):
        assert np.allclose(script.person_xy(t), [1.3, 0.0])
    assert {script.segment(t).kind for t in np.arange(0, 60, 0.1)} <= {"walk", "raise", "gesture", "blend", "lower", "pause"}


def test_seeded_entries_come_from_both_sides_outside_the_view_to_spots_inside_and_outside_it():
    sides, spot_outside = set(), []
    for seed in range(40):
        script = Script(sim_cfg("sim.person_seeded_path=true", f"sim.seed={seed}"))
        start, spot = script.start_xy, script.spot_xy
        sides.add(int(np.sign(start[1])))
        assert abs(np.arctan2(start[1], start[0])) > HALF_FOV_RAD  # appears outside the view at pan 0
        bearing = np.degrees(np.arctan2(spot[1], spot[0]))
        assert -55.0 <= bearing <= 55.0 and 1.1 <= np.hypot(*spot) <= 1.6
        spot_outside.append(abs(np.radians(bearing)) > HALF_FOV_RAD)
        assert np.allclose(script.person_xy(script.walk_s + 0.01), spot)
    assert sides == {-1, 1}
    assert 0 < sum(spot_outside) < len(spot_outside)


def test_the_same_seed_gives_the_same_path_and_another_seed_another():
    a = Script(sim_cfg("sim.person_seeded_path=true", "sim.seed=5", "sim.person_step_max_m=0.5"))
    b = Script(sim_cfg("sim.person_seeded_path=true", "sim.seed=5", "sim.person_step_max_m=0.5"))
    c = Script(sim_cfg("sim.person_seeded_path=true", "sim.seed=6", "sim.person_step_max_m=0.5"))
    times = np.arange(0.0, 60.0, 0.25)
    pa, pb, pc = ([s.person_xy(t) for t in times] for s in (a, b, c))
    assert np.allclose(pa, pb) and not np.allclose(pa, pc)


def test_gestures_are_the_same_with_or_without_a_seeded_path():
    plain = Script(sim_cfg("sim.seed=2"))
    seeded = Script(sim_cfg("sim.seed=2", "sim.person_seeded_path=true", "sim.person_step_max_m=0.5"))
    g1 = [s for s in (plain.segment(t) for t in np.arange(3, 80, 0.05)) if s.kind == "gesture"]
    g2 = [s for s in (seeded.segment(t) for t in np.arange(3, 120, 0.05)) if s.kind == "gesture"]
    assert np.allclose(g1[0].points, g2[0].points) and g1[0].gesture == g2[0].gesture


def test_the_person_steps_to_a_new_place_between_gestures_only():
    script = Script(sim_cfg("sim.person_seeded_path=true", "sim.seed=1", "sim.person_step_max_m=0.6"))
    places = []
    for t in np.arange(script.walk_s, 150.0, 0.05):
        seg = script.segment(t)
        if seg.kind in ("raise", "gesture", "blend", "lower"):
            assert np.allclose(seg.base0, seg.base1)  # still while gesturing
            if not places or not np.allclose(places[-1], seg.base0):
                places.append(seg.base0.copy())
    steps = [np.linalg.norm(b - a) for a, b in zip(places, places[1:])]
    assert len(steps) >= 5 and all(0.2 <= s <= 0.61 for s in steps)
    for xy in places:
        assert abs(np.degrees(np.arctan2(xy[1], xy[0]))) <= 55.0


def test_a_delayed_entry_keeps_the_person_out_of_the_image_until_then():
    cfg = sim_cfg("sim.person_enter_s=1.0", "sim.person_start_side_m=-0.3")
    frames = list(render_sequence(cfg, 45))
    before = [t for i, _, t in frames if i / 30.0 < 0.99]
    after = [t for i, _, t in frames if i / 30.0 > 1.01]
    assert all(t["person"]["state"] == "absent" and t["person"]["pixels"] == 0 and t["person_bbox"] is None
               for t in before)
    assert all(t["person"]["pixels"] > 500 for t in after)


@pytest.mark.parametrize("side_m", [0.5, -0.5])
def test_truth_centroid_signs_and_a_head_turned_to_the_person_centres_them(side_m):
    """Pan + turns the camera to the robot's left (URDF axis z); image u grows to the robot's right."""
    cfg = sim_cfg(f"sim.person_start_side_m={side_m}", "sim.person_walk_speed_m_s=3.0", "sim.person_distance_m=1.5")
    ahead = [t for _, _, t in render_sequence(cfg, 20)][-1]["person"]
    bearing = np.arctan2(side_m, 1.5)
    assert abs(ahead["bearing_rad"] - 0.0) < 1e-6  # walked to the spot straight ahead
    cfg = sim_cfg(f"sim.person_start_side_m={side_m}", "sim.person_walk_speed_m_s=0.05", "sim.person_distance_m=1.5")
    still = [t for _, _, t in render_sequence(cfg, 3)][-1]["person"]  # barely moved from the start
    assert (still["centroid_px"][0] < 80) == (side_m > 0)
    turned = [t for _, _, t in render_sequence(cfg, 3, head=lambda t: (float(bearing), 0.0))][-1]["person"]
    assert abs(turned["centroid_px"][0] - 80.0) < 6.0


def test_gesture_names_are_data_in_common_and_match_the_library():
    from sim.gesture_library import GESTURE_NAMES as LIBRARY
    assert tuple(GESTURE_NAMES) == tuple(LIBRARY)
    with pytest.raises(ConfigError, match=r"\[sim\] gestures = 'spiral'"):
        sim_cfg('sim.gestures=["spiral"]')
    # Loading the config imports nothing from sim/.
    code = "import sys, common.config as c; c.load_config(); print(sorted(m for m in sys.modules if m.split('.')[0] == 'sim'))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("item", ["sim.person_bearing_range_deg=[30, -30]", "sim.person_start_range_m=[1.0]",
                                  "sim.person_distance_range_m=[0.1, 2.0]", "sim.person_step_max_m=-1"])
def test_bad_person_ranges_are_one_line_errors(item):
    with pytest.raises(ConfigError) as err:
        sim_cfg(item)
    assert "\n" not in str(err.value) and item.split("=")[0].split(".")[1] in str(err.value)
