"""Named scenes for the sensing tests and benches, on top of ``sim.frames.render_sequence``: what each camera
motion model must handle (a fixed camera, a panning head, a hand-held camera) and blue that is not a glove.

A *fixed camera* is the head camera with the head still, its frames consumed without head poses.
Every frame's truth has, besides the world's (glove, person box), ``truth["blue"]``: one entry per blue
distractor in the scene (its pixels, box and centroid in the image, ``in_view``, and ``near_glove``: the
share of the ring of one to two glove radii around the glove covered by it), and
``truth["second_person"]`` where a second person walks by. ``Scene.model`` says which camera motion model
(``sensing.camera_motion``) the scene is for; ``head_pose(truth)`` is the head pose a ``head`` model gets.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import pybullet as p

from common.config import load_config
from common.config.sim import SimConfig
from sim import room
from sim.frames import HeadPath, render_sequence
from sim.person import GLOVE, SHIRT, SKIN, PersonBody
from sim.script import REST
from sim.world import World

#: Blues of the distractors (RGBA). Road-sign blue and the wall's blue are in the glove's hue band but
#: darker / paler than it; navy is dark blue clothing; GLOVE is the glove's own blue.
ROAD_SIGN_BLUE = (0.0, 0.35, 0.70, 1)
NAVY = (0.08, 0.12, 0.35, 1)
WALL_BLUE = (0.30, 0.45, 0.85, 1)
GREY_SHIRT = (0.45, 0.50, 0.42, 1)
BALL_RADIUS_M = 0.06
Path3 = Callable[[float], "tuple[float, float, float] | None"]
_HIDDEN = (0.0, 0.0, -5.0)


def _box(mask: np.ndarray) -> list[float] | None:
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if len(rows) == 0:
        return None
    return [float(cols[0]), float(rows[0]), float(cols[-1] - cols[0] + 1), float(rows[-1] - rows[0] + 1)]


def region_truth(world: World, ids: set[int], glove: dict[str, Any] | None) -> dict[str, Any]:
    """Where the bodies ``ids`` show in the last render: pixels, box, centroid (pixel j spans [j, j+1)),
    and ``near_glove``, the share of the ring between one and two glove radii around the glove they cover."""
    mask = np.isin(world.seg, list(ids))
    rows, cols = np.nonzero(mask)
    out: dict[str, Any] = {"pixels": int(len(rows)), "in_view": bool(len(rows) >= 4), "bbox": _box(mask),
                           "centroid": None, "near_glove": 0.0}
    if len(rows):
        out["centroid"] = [round(float(cols.mean()) + 0.5, 2), round(float(rows.mean()) + 0.5, 2)]
    if glove is not None and glove.get("fraction", 0.0) > 0 and len(rows):
        h, w = mask.shape
        vv, uu = np.mgrid[0:h, 0:w] + 0.5
        d = np.hypot(uu - glove["u"], vv - glove["v"])
        ring = (d >= glove["radius_px"]) & (d < 2 * glove["radius_px"])
        out["near_glove"] = round(float(mask[ring].mean()) if ring.any() else 0.0, 3)
    return out


class _Prop:
    """What ``render_sequence`` asks of a scene prop (``extras``); each step does nothing unless overridden."""

    def build(self, world: World) -> None:
        """Once, on the new world (make bodies, change colours, the person's script)."""

    def place(self, t_s: float, world: World) -> None:
        """Before every render (sub-frames included)."""

    def add_truth(self, truth: dict[str, Any], world: World) -> None:
        """After the frame time's render (``world.seg`` is its segmentation)."""


class _Blue(_Prop):
    """A blue distractor: its body ids give its truth, appended to ``truth["blue"]``."""

    name = "blue"
    ids: set[int] = set()

    def add_truth(self, truth: dict[str, Any], world: World) -> None:
        entry = {"name": self.name, **region_truth(world, self.ids, truth.get("glove"))}
        truth.setdefault("blue", []).append(entry)


class Ball(_Blue):
    """A glove-blue ball along ``path(t_s)`` (world x, y, z of its centre; None: out of the room)."""

    def __init__(self, name: str, path: Path3, radius_m: float = BALL_RADIUS_M, rgba=GLOVE) -> None:
        self.name, self.path, self.radius_m, self.rgba = name, path, radius_m, rgba

    def build(self, world: World) -> None:
        self.body = room.body(world.client, p.GEOM_SPHERE, (self.radius_m,), _HIDDEN, self.rgba)
        self.ids = {self.body}

    def place(self, t_s: float, world: World) -> None:
        at = self.path(t_s) or _HIDDEN
        p.resetBasePositionAndOrientation(self.body, list(at), [0, 0, 0, 1], physicsClientId=world.client)


class Sign(_Blue):
    """A flat blue panel (a road sign, a poster) at ``pos`` with half extents ``half`` (m)."""

    def __init__(self, name: str, pos, half, rgba=ROAD_SIGN_BLUE) -> None:
        self.name, self.pos, self.half, self.rgba = name, pos, half, rgba

    def build(self, world: World) -> None:
        self.ids = {room.body(world.client, p.GEOM_BOX, self.half, self.pos, self.rgba)}


class Clothes(_Blue):
    """The person's shirt (torso and sleeves) in ``rgba``."""

    def __init__(self, name: str, rgba) -> None:
        self.name, self.rgba = name, rgba

    def build(self, world: World) -> None:
        parts = world.person.parts
        self.ids = {parts[k] for k in ("torso", "arm_l", "upper_r")}
        for pid in self.ids:
            p.changeVisualShape(pid, -1, rgbaColor=list(self.rgba), physicsClientId=world.client)


class Wall(_Blue):
    """One of the room's walls (``room.build_room`` names) painted ``rgba``."""

    def __init__(self, name: str, wall: str, rgba=WALL_BLUE) -> None:
        self.name, self.wall, self.rgba = name, wall, rgba

    def build(self, world: World) -> None:
        self.ids = {world.room[self.wall]}
        p.changeVisualShape(world.room[self.wall], -1, rgbaColor=list(self.rgba), physicsClientId=world.client)


class BareHand(_Prop):
    """The person wears no glove (a skin-coloured hand): there is no glove in any frame (truth["glove"] None,
    truth["bare_hand"] the hand's own truth)."""

    def build(self, world: World) -> None:
        p.changeVisualShape(world.person.glove, -1, rgbaColor=list(SKIN), physicsClientId=world.client)

    def add_truth(self, truth: dict[str, Any], world: World) -> None:
        truth["bare_hand"], truth["glove"] = truth["glove"], None


class SecondPerson(_Prop):
    """Another person, bare-handed, hands behind the back, walking along ``path(t_s)`` (world x, y; None: away)."""

    def __init__(self, path: Callable[[float], "tuple[float, float] | None"], shirt=GREY_SHIRT) -> None:
        self.path, self.shirt = path, shirt

    def build(self, world: World) -> None:
        self.body = PersonBody(world.client)
        for pid in self.body.parts.values():
            rgba = p.getVisualShapeData(pid, physicsClientId=world.client)[0][7]
            if np.allclose(rgba, SHIRT):
                p.changeVisualShape(pid, -1, rgbaColor=list(self.shirt), physicsClientId=world.client)
        p.changeVisualShape(self.body.glove, -1, rgbaColor=list(SKIN), physicsClientId=world.client)

    def place(self, t_s: float, world: World) -> None:
        xy = self.path(t_s)
        if xy is None:
            self.body.hide()
            return
        ahead = self.path(t_s + 0.05)
        walking = ahead is not None and float(np.hypot(ahead[0] - xy[0], ahead[1] - xy[1])) > 1e-4
        self.body.pose(xy, REST, t_s, walking)

    def add_truth(self, truth: dict[str, Any], world: World) -> None:
        truth["second_person"] = region_truth(world, self.body.ids, None)


class Sway(_Prop):
    """The person walks about while drawing: ``sway(s)`` (dx, dy) m from where they stopped (``Script.sway``)."""

    def __init__(self, sway: Callable[[float], np.ndarray]) -> None:
        self.sway = sway

    def build(self, world: World) -> None:
        world.script.sway = self.sway


class Leave(_Prop):
    """At the first pause from ``after_s`` on, the person walks out to ``to_xy`` and is gone (``Script.leave``)."""

    def __init__(self, after_s: float, to_xy: tuple[float, float]) -> None:
        self.after_s, self.to_xy = after_s, to_xy

    def build(self, world: World) -> None:
        world.script.leave(self.after_s, self.to_xy)


# --- paths -------------------------------------------------------------------------------------------


def linear(t0_s: float, t1_s: float, a, b) -> Callable[[float], "tuple | None"]:
    """From point ``a`` at ``t0_s`` to ``b`` at ``t1_s`` in a straight line; None outside that time."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)

    def at(t_s: float):
        if not t0_s <= t_s <= t1_s:
            return None
        s = (t_s - t0_s) / (t1_s - t0_s)
        return tuple(float(x) for x in a + s * (b - a))
    return at


def legs(*pieces: Callable[[float], "tuple | None"]) -> Callable[[float], "tuple | None"]:
    """The first piece that has a place at ``t_s`` (pieces in time order)."""
    def at(t_s: float):
        return next((x for x in (piece(t_s) for piece in pieces) if x is not None), None)
    return at


def roll(t0_s: float, duration_s: float, x_m: float, y_from: float, y_to: float,
         radius_m: float = BALL_RADIUS_M) -> Path3:
    """A ball rolling on the floor across the view at depth ``x_m``."""
    return linear(t0_s, t0_s + duration_s, (x_m, y_from, radius_m), (x_m, y_to, radius_m))


def throw(t0_s: float, duration_s: float, x_m: float, y_from: float, y_to: float, z0_m: float,
          apex_m: float) -> Path3:
    """A ball thrown across the view at depth ``x_m`` in a parabola from height ``z0_m`` up to ``apex_m`` and
    down to ``z0_m`` again."""
    line = linear(t0_s, t0_s + duration_s, (x_m, y_from, z0_m), (x_m, y_to, z0_m))

    def at(t_s: float):
        xyz = line(t_s)
        if xyz is None:
            return None
        s = (t_s - t0_s) / duration_s
        return (xyz[0], xyz[1], xyz[2] + 4 * (apex_m - z0_m) * s * (1 - s))
    return at


def pan(still_s: float, sweep_s: float, pan_rad: float = 0.25, tilt_rad: float = 0.05) -> HeadPath:
    """Still, then one sweep of +-``pan_rad`` pan and +-``tilt_rad`` tilt over ``sweep_s`` (like the bench's
    moving-head scene), then still again."""
    def at(t_s: float) -> tuple[float, float]:
        if still_s <= t_s < still_s + sweep_s:
            s = (t_s - still_s) / sweep_s
            return pan_rad * np.sin(2 * np.pi * s), tilt_rad * np.sin(4 * np.pi * s)
        return 0.0, 0.0
    return at


def hand_held(still_s: float, sweep_s: float, pan_rad: float = 0.25, shake_rad: float = 0.004) -> HeadPath:
    """A camera held in the hand: one pan sweep like ``pan``'s (no tilt), and always a little shake (two tremors)."""
    sweep = pan(still_s, sweep_s, pan_rad, 0.0)

    def at(t_s: float) -> tuple[float, float]:
        shake = shake_rad * np.array([np.sin(2 * np.pi * 1.7 * t_s), np.sin(2 * np.pi * 2.3 * t_s + 1.0)])
        return sweep(t_s)[0] + float(shake[0]), float(shake[1])
    return at


def to_and_fro(amplitude_m: float, period_s: float) -> Callable[[float], np.ndarray]:
    """Sideways (world y) there and back, starting at 0 with the largest speed ``4 A / period`` (a triangle)."""
    return lambda s: np.array([0.0, amplitude_m * room.triangle(s + period_s / 4, period_s)])


# --- the recipes ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scene:
    """A named recipe: frames to render, ``render_sequence`` options and SimConfig overrides, fresh props."""

    name: str
    doc: str
    frames: int
    #: The camera motion model the frames are for: ``fixed`` / ``image`` (no head pose), ``head`` (head poses).
    model: str
    options: dict[str, Any] = field(default_factory=dict)
    extras: Callable[[], list] = list
    head: HeadPath | None = None
    #: From this frame on the person stands (or walks about) in the view: the walk-in is over.
    settled_from: int = 0
    #: The frames are those of the scene named here with the light changed by ``relight(i)`` after rendering,
    #: exactly as the sim's ``brightness`` does it (so the render is shared).
    like: str | None = None
    relight: Callable[[int], float] | None = None

    @property
    def head_poses(self) -> bool:
        return self.model == "head"

    def render(self, cfg: SimConfig | None = None) -> list[tuple[int, np.ndarray, dict[str, Any]]]:
        if self.like is not None:
            return relit(scene(self.like).render(cfg), self.relight)
        cfg = load_config().sim if cfg is None else cfg
        return list(render_sequence(cfg, self.frames, head=self.head, extras=self.extras(), **self.options))


def relit(frames: list[tuple[int, np.ndarray, dict[str, Any]]],
          brightness: Callable[[int], float]) -> list[tuple[int, np.ndarray, dict[str, Any]]]:
    """The frames with frame i's image scaled by ``brightness(i)`` (the sim's own arithmetic, ``World.render``)."""
    out = []
    for i, image, truth in frames:
        b = brightness(i)
        if b != 1.0:
            image = np.clip(image.astype(np.float32) * b, 0, 255).astype(np.uint8)
        out.append((i, image, truth))
    return out


def render_named(name: str, cache: dict[str, list] | None = None) -> list[tuple[int, np.ndarray, dict[str, Any]]]:
    """A scene's frames, each render kept in ``cache`` (by scene name) and shared by the scenes made ``like`` it."""
    cache = {} if cache is None else cache
    recipe = scene(name)
    if name not in cache:
        if recipe.like is not None:
            cache[name] = relit(render_named(recipe.like, cache), recipe.relight)
        else:
            cache[name] = recipe.render()
    return cache[name]


def head_pose(truth: dict[str, Any]) -> tuple[float, float] | None:
    """The pose the head's servos report for a frame, as ``HumanSearch`` takes it: (azimuth + right,
    elevation + down) rad, from the sim's (pan + left, tilt + down); None when the head was not driven."""
    if truth.get("head") is None:
        return None
    pan_rad, tilt_rad = truth["head"]
    return -float(pan_rad), float(tilt_rad)


#: A fixed camera on a plain wall: no furniture, the person close (1.0 m) walking in from 2.2 m to the side
#: after 1 s of empty room; they stop at frame 112 and raise the hand ~10 frames later.
FIXED = {"clutter": False, "person_distance_m": 1.0, "person_enter_s": 1.0, "gesture_repetitions": 2}
FIXED_SETTLED = 115
#: Blue-not-glove scenes: the default room, the person at 1.3 m walking in from just outside the view
#: (0.5 s .. 2.5 s), one repetition per gesture and 2 s pauses (hand hidden) between them: drawing on frames
#: ~85-160 and ~240-, the hand down on 171-231.
BLUE = {"person_enter_s": 0.5, "person_start_side_m": -1.6, "pause_s": 2.0, "gesture_repetitions": 1}
BLUE_SETTLED = 78
#: The ball scenes: the same with 2 s of empty room first (drawing ~130-215 and ~285-).
BALLS = dict(BLUE, person_enter_s=2.0)
BALLS_SETTLED = 123
#: A road sign on the back wall behind where the glove draws (it leaves the view while the head pans right) ...
SIGN = ("sign", (3.77, 0.8, 0.85), (0.01, 0.25, 0.18))
#: ... and one above and left of the person's shoulder (the hand-held scene).
HIGH_SIGN = ("sign", (3.77, 1.0, 1.3), (0.01, 0.25, 0.18))
#: The head's sweep in the panning scenes: still for 1 s, +-0.25 rad pan and +-0.05 rad tilt over 7.5 s.
PAN = pan(1.0, 7.5)


def _balls() -> list:
    """A glove-blue ball rolled across the empty room, thrown while the person walks in, rolled and thrown while
    they draw, rolled in the pause (the hand down) and thrown again in the second gesture."""
    return [Ball("ball_rolled", legs(roll(0.3, 1.5, 2.3, 1.4, -1.4), roll(5.0, 1.5, 2.3, -1.4, 1.4),
                                     roll(7.5, 1.5, 2.3, 1.4, -1.4))),
            Ball("ball_thrown", legs(throw(2.5, 1.0, 1.8, 1.4, -1.4, 0.9, 1.7), throw(6.0, 1.0, 1.8, -1.4, 1.4, 0.8, 1.6),
                                     throw(9.8, 1.0, 1.8, 1.4, -1.4, 0.9, 1.5)))]


def _two_people() -> list:
    """A bare-handed person passing behind (2.5 m) while the first draws, then coming to stand beside them."""
    behind = linear(4.0, 7.5, (2.5, 2.2), (2.5, -2.2))
    beside = legs(linear(8.0, 9.5, (1.4, -2.2), (1.4, -0.75)), linear(9.5, 11.5, (1.4, -0.75), (1.4, -0.75)),
                  linear(11.5, 13.0, (1.4, -0.75), (1.4, -2.2)))
    return [SecondPerson(legs(behind, beside))]


def _catalogue() -> list[Scene]:
    scenes = [
        # --- a fixed camera: sensing.camera_motion = fixed ---
        Scene("fixed_walk_in", "a person walks in close (1.0 m) to a fixed camera on a plain wall, stops and draws",
              360, "fixed", dict(FIXED), settled_from=FIXED_SETTLED),
        Scene("fixed_walk_across", "the person walks to and fro across the view while drawing (+-0.4 m, 0.16 m/s)",
              300, "fixed", dict(FIXED, person_distance_m=1.3), lambda: [Sway(to_and_fro(0.4, 10.0))],
              settled_from=FIXED_SETTLED),
        Scene("fixed_two_people", "a second person (no glove) passes behind, then comes to stand beside the first, "
              "who draws", 390, "fixed", dict(FIXED, person_distance_m=1.2), _two_people, settled_from=FIXED_SETTLED),
        Scene("fixed_light_drop", "fixed_walk_in with the light 30 % lower from frame 165, mid-gesture, in one step",
              360, "fixed", settled_from=FIXED_SETTLED, like="fixed_walk_in",
              relight=lambda i: 1.0 if i < 165 else 0.7),
        Scene("fixed_blue_ball", "glove-blue balls rolled and thrown: across the empty room, while the person walks "
              "in, while they draw and in the pause", 330, "fixed", dict(BALLS, clutter=False, person_distance_m=1.2),
              _balls, settled_from=BALLS_SETTLED),
        Scene("fixed_there_at_start", "the person is already in view when the camera starts (the memory's first frame "
              "holds them), then steps 0.6 m aside and draws: where they stood is a ghost", 300, "fixed",
              dict(FIXED, person_enter_s=0.0, person_distance_m=1.5, person_start_side_m=0.6), settled_from=60),
        Scene("fixed_leave", "the person draws one gesture, then walks out of the view; the room is empty after",
              390, "fixed", dict(FIXED), lambda: [Leave(4.0, (1.0, 2.4))], settled_from=FIXED_SETTLED),
        # --- a camera in the hand: sensing.camera_motion = image (frames without head poses) ---
        Scene("hand_held", "a hand-held camera (a +-0.25 rad pan over 7.5 s and a little shake) on a person "
              "standing and drawing, a road sign on the wall", 270, "image", dict(BLUE), lambda: [Sign(*HIGH_SIGN)],
              hand_held(1.0, 7.5), settled_from=BLUE_SETTLED),
    ]
    # --- blue that is not a glove, each with the camera fixed and panning (the head model: head poses given) ---
    blue = {
        "sign": ("a road-sign-blue panel on the back wall behind the drawing hand", lambda: [Sign(*SIGN)]),
        "navy_shirt": ("the person wears a dark-blue (navy) shirt", lambda: [Clothes("shirt", NAVY)]),
        "blue_shirt": ("the person wears a shirt of the glove's own blue", lambda: [Clothes("shirt", GLOVE)]),
        "blue_wall": ("the back wall behind the person is painted a paler blue of the glove's hue",
                      lambda: [Wall("wall", "back_wall")]),
    }
    for key, (doc, extras) in blue.items():
        scenes.append(Scene(f"fixed_{key}", doc + " (fixed camera)", 270, "fixed", dict(BLUE), extras,
                            settled_from=BLUE_SETTLED))
        scenes.append(Scene(f"pan_{key}", doc + " (the head pans +-0.25 rad from 1 s to 8.5 s)", 270, "head",
                            dict(BLUE), extras, PAN, settled_from=BLUE_SETTLED))
    scenes.append(Scene("pan_blue_ball", "the balls of fixed_blue_ball in the default room, the head panning from "
                        "1 s to 8.5 s", 330, "head", dict(BALLS), _balls, PAN, settled_from=BALLS_SETTLED))
    scenes.append(Scene("bare_hand_blue_shirt", "no glove at all: the person in a glove-blue shirt draws with a bare "
                        "hand (fixed camera)", 240, "fixed", dict(BLUE),
                        lambda: [Clothes("shirt", GLOVE), BareHand()], settled_from=BLUE_SETTLED))
    return scenes


SCENES = {s.name: s for s in _catalogue()}

def scene(name: str, **changes: Any) -> Scene:
    """The named scene, with fields replaced by ``changes`` (e.g. ``frames=120``)."""
    if name not in SCENES:
        raise KeyError(f"no scene {name!r}; scenes are: {', '.join(SCENES)}")
    return dataclasses.replace(SCENES[name], **changes) if changes else SCENES[name]
