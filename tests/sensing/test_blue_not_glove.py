"""Blue that is not a glove: a road sign behind the drawing hand, navy and glove-blue shirts, a blue wall, balls
rolled and thrown, a bare hand on a blue shirt; each with the camera fixed (the ``fixed`` model) and panning
(the ``head`` model, head poses given). A false glove (found where none of the glove shows, or > 3 glove radii
from it, ``evaluation.tracking.false_glove``) on <= 1 % of frames, and the glove still found where it shows.

Today (fixed: follow_view=false; panning: head poses), found on visible frames / median px / false gloves:

    fixed_sign       0.75 / 0.17 / 0.000    pan_sign       0.74 / 0.22 / 0.000   (lost in front of the sign)
    fixed_navy_shirt 0.86 / 21.7 / 0.385    pan_navy_shirt 1.00 / 25.2 / 0.659   (the shirt is taken)
    fixed_blue_shirt 0.86 / 21.7 / 0.385    pan_blue_shirt 0.97 / 24.5 / 0.615
      (where the glove stands out from it: 0.96 / 0.39 on 48 frames;    0.98 / 30.2 on 46)
    fixed_blue_wall  0.64 / 0.17 / 0.189    pan_blue_wall  0.47 / 0.34 / 0.056
    fixed_blue_ball  1.00 / 0.25 / 0.000    pan_blue_ball  1.00 / 0.22 / 0.000   (pass today)
    bare_hand_blue_shirt  no glove / 0.463
Panning without head poses (follow_view=true, the image model) is no better; follow_view=false on the panning
scenes gives 0.29 false gloves on pan_sign.
"""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from camera_runs import brief, run, score

BLUE_SCENES = ["fixed_sign", "pan_sign", "fixed_navy_shirt", "pan_navy_shirt", "fixed_blue_shirt", "pan_blue_shirt",
               "fixed_blue_wall", "pan_blue_wall", "fixed_blue_ball", "pan_blue_ball", "bare_hand_blue_shirt"]
#: Where the glove's surround is this much of a blue of its own colour (the glove-blue shirt), no colour can
#: tell the glove from it: those frames do not count for the found rate (they do for false gloves).
GLOVE_BLUE_SHIRT = ("fixed_blue_shirt", "pan_blue_shirt")
SAME_BLUE_AROUND = 0.2


def blue_in_view_without_glove(steps) -> int:
    """Frames where none of the glove shows and a blue distractor does."""
    return sum(1 for s in steps if (s.truth["glove"] is None or s.truth["glove"]["fraction"] <= 0)
               and any(b["in_view"] for b in s.truth.get("blue", [])))


#: Known limit (docs/sensing.md, "Blue that is not a glove"): a glove that has just left a shirt of its own blue
#: is a piece of it for a few frames. Strict: a fix shows as an unexpected pass.
AFTER_A_SHIRT_OF_ITS_BLUE = "the glove is a piece of a shirt of its own blue for a few frames after leaving it"


def known_limit(names: list[str], limits: dict[str, str]) -> list:
    return [pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=limits[n])) if n in limits else n
            for n in names]


@pytest.mark.parametrize("name", BLUE_SCENES)
def test_blue_that_is_not_a_glove_is_not_reported(scene_run, name):
    """On the panning shirts a sleeve cut off by the arm, at the image's side, was taken for the glove on 3.3 %
    (navy) and 8.1 % (glove-blue) of the frames; a piece of clothing now becomes the glove only once its blob
    is a hand's shape and lies whole inside the image (``BlueTracks._promote_pieces``)."""
    steps = scene_run(name)
    assert blue_in_view_without_glove(steps) >= 50  # what the scene is about
    s = score(steps)
    assert s["false_glove_rate"] <= 0.01, brief(s)


@pytest.mark.parametrize("name", known_limit([n for n in BLUE_SCENES if not n.startswith("bare_hand")],
                                             {"fixed_blue_shirt": AFTER_A_SHIRT_OF_ITS_BLUE,
                                              "pan_blue_shirt": AFTER_A_SHIRT_OF_ITS_BLUE}))
def test_the_glove_is_found_beside_blue(scene_run, name):
    """Found >= 98 % of visible frames, median <= 1.5 px; on a glove-blue shirt, where the glove stands out from it."""
    steps = scene_run(name)
    if name in GLOVE_BLUE_SHIRT:
        steps = [s for s in steps if max([b["near_glove"] for b in s.truth["blue"]] or [0.0]) <= SAME_BLUE_AROUND]
    s = score(steps)
    assert s["visible_frames"] >= 40, brief(s)
    assert s["found_rate"] >= 0.98 and s["median_px"] <= 1.5, brief(s)


def test_a_blue_ball_before_anyone_enters_is_never_reported(scene_run):
    """``hand_requires_person``: the glove is searched for on a person only, so a glove-blue ball rolling through
    the empty room is never reported (searching the whole image without a person reports it on 42 of 42 frames)."""
    steps = scene_run("fixed_blue_ball")
    empty = [s for s in steps if s.truth["person"]["state"] == "absent"]
    assert sum(any(b["in_view"] for b in s.truth["blue"]) for s in empty) >= 30
    assert [s.truth["frame"] for s in empty if s.result.hand.found] == []


def with_glove_hue(frames, hue_of) -> list:
    """The frames with the glove's pixels (blue within its disc) set to OpenCV hue ``hue_of(i)`` (0-179),
    saturation and value kept."""
    out = []
    for i, image, truth in frames:
        glove = truth["glove"]
        if glove is None or glove["fraction"] <= 0:
            out.append((i, image, truth))
            continue
        hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
        rows, cols = np.mgrid[0:image.shape[0], 0:image.shape[1]] + 0.5
        disc = np.hypot(cols - glove["u"], rows - glove["v"]) <= 1.2 * glove["radius_px"] + 1
        blue = disc & (hsv[..., 0] >= 95) & (hsv[..., 0] <= 135) & (hsv[..., 1] >= 60)
        hsv[..., 0][blue] = hue_of(i)
        out.append((i, cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB), truth))
    return out


def test_violet_and_magenta_are_never_the_glove(scene_frames):
    """A glove of hue 131..160 (violet to magenta; each hue on a few frames, and 131 and 160 throughout) is never
    found, while the same glove at hue 120 is: the band's upper edge is where it should be, both ways."""
    frames = scene_frames("fixed_walk_in")[:200]  # the walk-in and the first gesture
    blue = score(run(with_glove_hue(frames, lambda i: 120), camera_motion="fixed"))
    assert blue["visible_frames"] >= 60 and blue["found_rate"] >= 0.98, brief(blue)
    for name, hue_of in (("131..160", lambda i: 131 + i % 30), ("131", lambda i: 131), ("160", lambda i: 160)):
        steps = run(with_glove_hue(frames, hue_of), camera_motion="fixed")
        found = [s.truth["frame"] for s in steps if s.result.hand.found]
        assert found == [], f"hue {name}: found on {len(found)} frames, first {found[:10]}"
