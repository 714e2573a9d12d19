"""The named scenes' parts (sim/scenes.py): the person walking about and leaving, props and their truth."""
import dataclasses

import numpy as np

from common.config import load_config
from sim.frames import render_sequence
from sim.scenes import SCENES, Ball, Sign, head_pose, relit, scene, to_and_fro
from sim.script import Script


def test_a_person_who_leaves_lowers_the_hand_walks_out_and_is_gone():
    script = Script(load_config().sim)
    set_off = script.leave(4.0, (1.3, 2.5))
    assert script.segment(set_off - 0.01).kind == "lower" and script.segment(set_off + 0.01).kind == "walk"
    walk = script.segment(set_off + 0.01)
    assert np.allclose(script.person_xy(walk.t1_s), (1.3, 2.5))
    assert script.segment(walk.t1_s + 0.01).kind == "absent" and script.segment(1e6).kind == "absent"


def test_a_swaying_person_walks_about_from_where_they_stopped():
    script = Script(load_config().sim)
    script.sway = to_and_fro(0.4, 10.0)
    assert np.allclose(script.person_xy(script.stop_s), script.spot_xy)
    assert np.allclose(script.person_xy(script.stop_s + 2.5), script.spot_xy + [0.0, 0.4])
    assert script.moving(script.stop_s + 1.0)  # walking while drawing


def test_props_have_their_own_truth_and_are_not_the_person():
    """A sign and a ball made after the person: each in ``truth["blue"]``, neither in the person's box."""
    cfg = dataclasses.replace(load_config().sim, person_enter_s=5.0)  # an empty room
    ball = Ball("ball", lambda t: (2.0, 0.0, 0.8))
    frames = list(render_sequence(cfg, 2, extras=[Sign("sign", (3.77, 0.8, 1.0), (0.01, 0.2, 0.15)), ball]))
    truth = frames[-1][2]
    assert truth["person_bbox"] is None
    sign, seen = truth["blue"][0], truth["blue"][1]
    assert sign["name"] == "sign" and sign["in_view"] and sign["pixels"] > 100
    assert seen["in_view"] and abs(seen["centroid"][0] - 80.5) < 1.0  # straight ahead


def test_the_scenes_say_what_moves_the_camera():
    """A fixed scene's head never moves; a panning or hand-held one's does; every scene fits a test's budget."""
    for recipe in SCENES.values():
        assert recipe.model in ("fixed", "head", "image") and recipe.frames <= 450, recipe.name
        assert (recipe.head is None) == (recipe.model == "fixed"), recipe.name
    frames = scene("fixed_two_people", frames=1).render()
    assert frames[0][2]["second_person"]["pixels"] == 0 and frames[0][2]["head"] is None


def test_a_light_drop_is_the_sim_s_own_brightness_on_the_same_render():
    frames = list(render_sequence(load_config().sim, 1))
    darker = list(render_sequence(load_config().sim, 1, brightness=lambda i: 0.7))
    assert np.array_equal(relit(frames, lambda i: 0.7)[0][1], darker[0][1])
    assert head_pose({"head": (0.2, 0.1)}) == (-0.2, 0.1) and head_pose({"head": None}) is None
