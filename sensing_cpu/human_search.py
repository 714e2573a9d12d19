"""Human search by long-term memory and differential extraction (paper section 2.1).

The long-term memory is a background image learnt slowly (fast where nothing moves, almost
not at all under the person); a frame's difference from it, thresholded and cleaned, gives the
moving regions, and the largest one is the person. The memory is a panorama of the room by
direction (``sphere.py``), wider than the view: when the head pans or tilts, the turn (room
corners followed and fitted by a rotation, ``view_turn.py``) says where the view now looks, so
what turns out of view is remembered and what comes into view for the first time is seeded from
the frame. Outputs (box, centroid, masks) are in image pixels.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from common.camera import CameraModel
from common.config.camera import CameraConfig
from common.config.perception import SensingConfig
from sensing_cpu.colour_reduction import ColourReduction
from sensing_cpu.components import components
from sensing_cpu.sphere import Pose, Sphere
from sensing_cpu.view_turn import REGION_CHECK_PX, ViewTurn, dense_shift


#: The view counts as still after this many frames that turned less than STILL_PX each ...
STILL_AFTER, STILL_PX = 5, 0.05
#: ... and is then checked every STILL_CHECK_EVERY-th frame, or every HEAD_STILL_CHECK_EVERY-th while the
#: head's servos say the head stands still too (a base turn, the offset's drift: slow things).
STILL_CHECK_EVERY, HEAD_STILL_CHECK_EVERY = 3, 15
#: The dense refinement may move a corner fit by at most this much (px), or STRONG_REFINE_PX when the fit
#: was agreed by many corners: ECC weighs every pixel, so a person walking beside the room pulls it.
REFINE_PX, STRONG_REFINE_PX = 2.0, 0.5
#: ... and one it refined to at least this correlation is sure, however few corners there were.
MATCH_SURE = 0.9
#: A head move smaller than this (px since the last frame's view) is taken from the head's pose alone, on
#: all but every HEAD_TRUST_CHECK_EVERY-th frame (the servos' pose is within 0.4 px, p95, of the view in the sim).
HEAD_TRUST_PX, HEAD_TRUST_CHECK_EVERY = 2.0, 5
#: A turn told by the image alone must mend this many times the pixels it breaks (pixels that differ from the
#: memory without it and not with it, against the other way round; ``_still_explains``).
TURN_EXPLAINS = 2.0
#: The view's maps are kept for this many elevations (the last made).
ELEVATIONS_KEPT = 8
#: A still view is checked at once when the head's pose says it moved further than this (px).
HEAD_MOVED_PX = 1.0
#: In an unsure frame, a region is the tracked person when it overlaps their last box by this much.
KEEP_OVERLAP = 0.5
#: Share of the gap the head-to-memory offset closes per sure frame with the head still.
HEAD_OFFSET_RATE = 0.2
#: While the view turns, a fit agreed by fewer than this many times ``view_min_points`` corners is unsure.
UNSURE_POINTS = 2
#: The light is followed only when the memory has seen at least this share of the view beside the person
#: (a person 1 m from a fixed camera covers two thirds of it with their box and margin).
MIN_SEEN_FOR_LIGHT = 0.15
#: Where the person tracked last frame may be now: their box widened by this share of the image width.
#: Directions seen for the first time there are not taken into the memory yet (they would hold the
#: person: a ghost once they step away); the view's turn, the light and a restart are judged beside it.
PERSON_MARGIN = 0.05
#: A restart is judged on the view away from the tracked person (box and margin) when that is at least
#: this share of the view; otherwise it takes RELEARN_ALL of the whole view changed.
RELEARN_AWAY_MIN, RELEARN_ALL = 0.2, 0.9
#: A changed region is a ghost (the memory holds something the frame does not: a person seeded into it who
#: has moved on) when the frame's edges along its border are weaker than GHOST_EDGE_RATIO of the memory's
#: there (Cucchiara et al., "Detecting moving objects, ghosts and shadows", 2003). Checked every
#: GHOST_CHECK_EVERY-th frame; a ghost is taken into the memory from the frame at once.
GHOST_EDGE_RATIO, GHOST_CHECK_EVERY = 0.5, 5
#: ... and only where the memory's border has edges at all (mean Sobel magnitude, grey levels).
GHOST_MIN_EDGE = 8.0
#: A changed region more than this many times as tall as it is wide, away from the image's sides, is an edge
#: of the room the view is misplaced on by a few pixels (after a base turn the odometry is off until the
#: image corrects it), not a person: a person is a third to a fifth as wide as tall, and is only a sliver
#: where they come in at a side.
THIN_REGION_RATIO = 8


@dataclass
class Person:
    """The largest moving region: box [x, y, w, h] and centroid [u, v] in pixels."""

    bbox: list[float]
    centroid: list[float]
    area_px: int


def _edges(grey: np.ndarray) -> np.ndarray:
    """Sobel gradient magnitude (|dx| + |dy|, saturated to 8 bits)."""
    dx = cv2.convertScaleAbs(cv2.Sobel(grey, cv2.CV_16S, 1, 0))
    dy = cv2.convertScaleAbs(cv2.Sobel(grey, cv2.CV_16S, 0, 1))
    return cv2.add(dx, dy)


def _overlap(a: list[float], b: list[float]) -> float:
    """Intersection over the smaller of two [x, y, w, h] boxes."""
    w = min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0])
    h = min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1])
    if w <= 0 or h <= 0:
        return 0.0
    return w * h / max(min(a[2] * a[3], b[2] * b[3]), 1e-9)


class HumanSearch:
    """Background panorama + differential extraction; ``update(rgb)`` returns the person or None."""

    #: Brightness ratios closer to 1 than this are left to the running average.
    GAIN_DEADBAND = 0.03

    def __init__(self, cfg: SensingConfig, hfov_deg: float = CameraConfig.hfov_deg) -> None:
        self.cfg = cfg
        #: The camera motion model (``head``, ``fixed`` or ``image``; docs/sensing.md, "Camera motion").
        self.motion = cfg.motion_model()
        #: A fixed view needs no panorama: the memory is the image itself, learnt and compared in place.
        self._flat = self.motion == "fixed"
        #: The camera's horizontal field of view ([camera] hfov_deg); each frame's size gives the rest of its model.
        self.hfov_deg = hfov_deg
        self.canvas: np.ndarray | None = None   # float32 (H, W, 3): the remembered room, by direction
        self.known: np.ndarray | None = None    # uint8 (H, W): 1 where the canvas has been seen
        #: Where the view looks (azimuth, elevation) rad, relative to where the memory began (+ right, + down).
        self.pose: Pose = (0.0, 0.0)
        self.relearns = 0
        #: Changed regions found to be ghosts and taken into the memory (``_clear_ghosts``).
        self.ghosts = 0
        self._frames = 0
        #: Times the panorama was turned about the vertical to keep the view inside it (wide pans, base turns).
        self.recentres = 0
        #: Azimuth the panorama has been rolled by in all (rad): ``pose[0] + rolled_rad`` is the azimuth
        #: relative to where the memory began.
        self.rolled_rad = 0.0
        #: Frames passed over because the view turned and too few corners said where to (see ``unsure``).
        self.unsure_frames = 0
        #: True when the last frame's view turn was not trusted: nobody was reported, nothing learnt.
        self.unsure = False
        #: ECC correlation of the memory with the last frame the view turn was refined on.
        self.match = 1.0
        self._refined = False
        self._tracked: Person | None = None  # the person reported last frame
        self._head_offset: np.ndarray | None = None  # memory pose minus head pose
        self._last_head: Pose | None = None
        #: The moving regions of the last frame (0/1, image pixels).
        self.foreground: np.ndarray | None = None
        #: The pixels that differ from the memory, before the clean-up closes the body's gaps (0/1, image
        #: pixels): where a blue pixel is moving (the clean-up would add the blue wall seen between arm and body).
        self.changed: np.ndarray | None = None
        #: The person's region of the foreground (0/1, image pixels), None when no person was found.
        self.person_mask: np.ndarray | None = None
        #: The memory as the camera sees it now (float32, image pixels), None before the first frame.
        self.background: np.ndarray | None = None
        #: How far the view turned since the last frame (azimuth, elevation) rad: nonzero while the head moves.
        self.view_turn = (0.0, 0.0)
        self._sphere: Sphere | None = None
        self._turner: ViewTurn | None = None
        self._maps_pose: Pose | None = None
        self._view_maps: tuple[np.ndarray, np.ndarray] | None = None
        self._rect = (0, 0, 0, 0)
        self._pano_maps: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._pano_pose: Pose | None = None
        self._el_maps: dict[float, tuple[float, np.ndarray, np.ndarray]] = {}  # elevation -> (azimuth, maps)
        self._maps_sphere: Sphere | None = None  # the sphere they were made for
        self._still_frames = 0  # frames since the view last turned
        self._trusted = 0  # frames in a row turned by the head's pose alone
        self._velocity = np.zeros(2)
        self._prev_grey: np.ndarray | None = None
        self._kernel = np.ones((3, 3), np.uint8)
        self._exclude_kernel = np.ones((7, 7), np.uint8)
        self.reduce = ColourReduction(cfg.colour_levels)
        #: Set true to keep the last difference's images in ``stages`` (the report's Fig. 3); off live.
        self.keep_stages, self.stages = False, None

    def reset(self) -> None:
        self.canvas = None

    def _start(self, rgb: np.ndarray, head: Pose | None = None) -> None:
        h, w = rgb.shape[:2]
        if self._flat:
            shape = (h, w)
            self._rect, self._inside = (0, 0, w, h), np.ones(shape, np.uint8)
        else:
            if self._sphere is None or (self._sphere.width, self._sphere.height) != (w, h):
                self._sphere = Sphere(CameraModel(self.hfov_deg, w, h), self.cfg.tilt_memory_margin)
                self._turner = ViewTurn(self._sphere, self.cfg.view_min_points)
            shape = self._sphere.shape
        self.canvas = np.zeros((*shape, 3), np.float32)
        self.known = np.zeros(shape, np.uint8)
        self._all_known = False
        self.pose, self._maps_pose, self._pano_pose = (0.0, 0.0), None, None
        self.rolled_rad = 0.0
        self._tracked = None
        # The memory begins at pose (0, 0) wherever the head looks now.
        self._head_offset = None if head is None else -np.array(head, dtype=float)
        self._last_head = head
        self.foreground = np.zeros((h, w), np.uint8)
        self.changed = self.foreground
        self._velocity = np.zeros(2)
        self._prev_grey = None if self._flat else ViewTurn.grey(rgb)
        self._still_frames = 0
        self._look(self.pose)
        self._seed(self._frame_on_panorama(rgb))
        self.background = self._render()

    def _look(self, pose: Pose) -> bool:
        """Point the view at ``pose`` (maps made once per pose); False when it would leave the panorama."""
        if self._maps_pose == pose or self._flat:
            return True
        maps = self._view_maps_at(pose)
        rect = Sphere.footprint(maps)
        if not self._sphere.contains(rect):
            return False
        self._maps_pose, self._view_maps, self._rect = pose, maps, rect
        return True

    def _view_maps_at(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """``Sphere.view_maps``, made once per elevation (the last ``ELEVATIONS_KEPT``): a pan adds the same
        azimuth to every ray, so the maps at another azimuth are the same maps moved along the panorama's
        columns (exact)."""
        key = pose[1]
        if self._maps_sphere is not self._sphere:
            self._maps_sphere, self._el_maps = self._sphere, {}
        cached = self._el_maps.get(key)
        if cached is None:
            mx, my = self._sphere.view_maps(pose)
            if mx.max() - mx.min() > self._sphere.shape[1] / 2:
                return mx, my  # across the seam at +-pi: not moved whole
            if len(self._el_maps) >= ELEVATIONS_KEPT:
                self._el_maps.pop(next(iter(self._el_maps)))  # the oldest made
            self._el_maps[key] = (pose[0], mx, my)
            return mx, my
        a0, mx, my = cached
        return mx + np.float32(self._sphere.fa * (pose[0] - a0)), my

    def _look_or_recentre(self, pose: Pose) -> Pose | None:
        """``_look(pose)``; if that leaves the panorama, turn the panorama about the vertical so ``pose`` looks
        at its middle and look again. The pose looked at, None if still outside (tilted off it).

        A panorama all around turns exactly (its columns are a whole turn); ``self.pose`` moves with it.
        """
        if self._look(pose):
            return pose
        columns = int(round(pose[0] * self._sphere.fa))
        if abs(columns) < 1:
            return None
        self.canvas = np.roll(self.canvas, -columns, axis=1)
        self.known = np.roll(self.known, -columns, axis=1)
        if not self._sphere.around:  # what rolled round from the far side is not that part of the room
            gone = slice(self.known.shape[1] - columns, None) if columns > 0 else slice(None, -columns)
            self.canvas[:, gone] = 0.0
            self.known[:, gone] = 0
        turn = columns / self._sphere.fa
        self.pose = (self.pose[0] - turn, self.pose[1])
        if self._head_offset is not None:
            self._head_offset[0] -= turn
        self._maps_pose = self._pano_pose = None
        self.recentres += 1
        self.rolled_rad += turn
        pose = (pose[0] - turn, pose[1])
        return pose if self._look(pose) else None

    def _panorama_maps(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where each panorama pixel of the view's footprint lies in the view (made once per pose)."""
        if self._flat:
            return None, None, self._inside
        if self._pano_pose != self._maps_pose:
            self._pano_maps = self._sphere.panorama_maps(self._maps_pose, self._rect)
            self._pano_pose = self._maps_pose
        return self._pano_maps

    def _region(self, array: np.ndarray) -> np.ndarray:
        x0, y0, x1, y1 = self._rect
        return array[y0:y1, x0:x1]

    def _frame_on_panorama(self, rgb: np.ndarray) -> np.ndarray:
        if self._flat:
            return rgb
        mx, my, _ = self._panorama_maps()
        return cv2.remap(rgb, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float32)

    def _render(self) -> np.ndarray:
        """The memory as the camera sees it now (a fixed view's memory is the image itself, not a copy)."""
        if self._flat:
            return self.canvas
        return cv2.remap(self.canvas, *self._view_maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def _memory_grey(self) -> np.ndarray:
        """The memory at the current maps' pose, grey uint8 (what corners and ECC are found on)."""
        return ViewTurn.grey(cv2.convertScaleAbs(self._render()))

    def _seen_in_view(self) -> np.ndarray:
        """1 where the view at the current maps' pose looks at something the memory has seen."""
        if self._flat:
            return self.known
        return cv2.remap(self.known, *self._view_maps, cv2.INTER_NEAREST)

    def _seed(self, frame_p: np.ndarray, near: np.ndarray | None = None) -> None:
        """Directions seen for the first time take this frame's value, except ``near`` the person tracked
        (``_box_mask``, image pixels), which is seeded once the person has left it."""
        if self._flat and self._all_known:
            return  # a fixed view seen whole: nothing is seen for the first time again
        mx, my, inside = self._panorama_maps()
        known = self._region(self.known)
        unseen = (known == 0) & (inside > 0)
        if near is not None and unseen.any():
            near_p = near if self._flat else cv2.remap(near, mx, my, cv2.INTER_NEAREST,
                                                       borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            unseen &= near_p == 0
        if unseen.any():
            self._region(self.canvas)[unseen] = frame_p[unseen]
            known[unseen] = 1
        self._all_known = self._flat and bool(known.all())

    def _follow_view(self, grey: np.ndarray, person: np.ndarray | None, head: Pose | None,
                     near: np.ndarray | None) -> bool:
        """Turn the view to where the head now looks; False when it would leave the panorama.

        The prediction is the head's measured pose when there is one (plus the offset between the two,
        learnt while the head stands still: the start, a base turn), else the last turn repeated; the
        image then says where exactly, and where it cannot, the head's pose is taken (unsure).
        """
        self.view_turn = (0.0, 0.0)
        self.unsure = self._refined = False
        if self._flat:
            return True  # nothing moves a fixed camera's view
        prior, head_still = None, False
        if head is not None:
            if self._head_offset is None:
                self._head_offset = np.array(self.pose) - np.array(head)
            prior = (head[0] + self._head_offset[0], head[1] + self._head_offset[1])
            head_still = self._last_head is not None and \
                np.hypot(head[0] - self._last_head[0], head[1] - self._last_head[1]) * self._sphere.f < STILL_PX
            self._last_head = head
        head_moved = prior is not None and \
            np.hypot(prior[0] - self.pose[0], prior[1] - self.pose[1]) * self._sphere.f > HEAD_MOVED_PX
        every = HEAD_STILL_CHECK_EVERY if head_still else STILL_CHECK_EVERY
        if self._still_frames >= STILL_AFTER and self._still_frames % every and not head_moved:
            # A still view is checked every few frames only: the fit is against the memory, so a turn
            # that starts between two checks is caught whole at the next one (deep pyramid).
            self._still_frames += 1
            self._prev_grey = grey
            return True
        if prior is not None and self._trusted < HEAD_TRUST_CHECK_EVERY - 1 and \
                np.hypot(prior[0] - self.pose[0], prior[1] - self.pose[1]) * self._sphere.f < HEAD_TRUST_PX:
            # A small move of the head (following the person): its servos' pose, checked on the image
            # every few frames like a still view.
            return self._take_head_pose(prior, grey)
        self._trusted = 0
        guess = prior if prior is not None else (self.pose[0] + self._velocity[0], self.pose[1] + self._velocity[1])
        predicted = self._look_or_recentre(guess)
        if predicted is None:
            return False
        # Corners only where the memory sees the room: not in the box of the person tracked last frame
        # (their mask may miss what of them the memory holds, and those corners move with them).
        keep = np.ones_like(grey)
        if person is not None:
            keep = (cv2.dilate(person, self._exclude_kernel) == 0).view(np.uint8)
            if near is not None:
                keep[near > 0] = 0
        new = self._turner.turn(self._memory_grey(), grey, keep, predicted)
        if new is None and predicted != self.pose:
            # The head stopped or turned back: from the last pose, every corner.
            self._look(self.pose)
            new = self._turner.turn(self._memory_grey(), grey,
                                    np.ones_like(keep), self.pose)
        prev, self._prev_grey = self._prev_grey, grey
        if new is None and prior is None:
            # The person hides the room: follow what stood still from the last frame instead.
            step = (-self._velocity[0] * self._sphere.f, -self._velocity[1] * self._sphere.f)
            new = self._turner.turn(prev, grey, keep, self.pose, step)
            if new is None:  # nothing to tell by: the view stays where it was
                self.unsure = bool(np.any(self._velocity != 0.0))
                self._velocity[:] = 0.0
                self._still_frames = 0
                return self._look(self.pose)
        told = new is not None
        new = self._refine(new, grey, keep) if told else predicted  # nothing to tell by: the head's pose
        weak = not told or (self._turner.points < UNSURE_POINTS * self.cfg.view_min_points
                            and not (self._refined and self.match >= MATCH_SURE))
        if weak and prior is not None:
            new = predicted  # the image barely tells: the head's servos know better
        if prior is None and self._still_explains(new, predicted, grey):  # the image alone tells
            new = self.pose
        if np.hypot(new[0] - self.pose[0], new[1] - self.pose[1]) * self._sphere.f < STILL_PX:
            self._still_frames += 1
            new = self.pose  # too small to matter: keep the maps
        else:
            self._still_frames = 0
        new = self._look_or_recentre(new)
        if new is None:
            return False
        self._velocity = np.array(new) - np.array(self.pose)  # a recentre moved self.pose with the panorama
        self.pose = new
        self.view_turn = (float(self._velocity[0]), float(self._velocity[1]))
        # A turn told by few corners (a bare wall, blur) is not trusted to the pixel.
        self.unsure = self._still_frames == 0 and weak
        if head is not None and head_still and told and not self.unsure:
            # Where the image is sure and the head stands still, the offset follows (a base turn, calibration).
            self._head_offset += HEAD_OFFSET_RATE * (np.array(new) - np.array(head) - self._head_offset)
        return True

    def _still_explains(self, turned: Pose, predicted: Pose, grey: np.ndarray) -> bool:
        """With nothing but the image to tell by, a turn that starts is taken only when it explains the frame
        clearly better than no turn: it must mend ``TURN_EXPLAINS`` times the pixels it breaks. A person
        walking over a still room differs from the memory at either pose, and following them breaks the
        room's edges; a turn of the room mends them."""
        f = self._sphere.f
        if np.hypot(*self._velocity) * f >= STILL_PX or \
                np.hypot(turned[0] - self.pose[0], turned[1] - self.pose[1]) * f < REGION_CHECK_PX:
            return False  # the view was turning already, or too small a turn to matter
        differ, seen = [], None
        for pose in (self.pose, turned):
            if not self._look(pose):
                return False
            differ.append((cv2.absdiff(self._memory_grey(), grey) > self.cfg.difference_threshold).view(np.uint8))
            seen = self._seen_in_view() if seen is None else seen & self._seen_in_view()
        # Over what the memory has seen at both poses (a turn brings unseen room in at one edge), and only the
        # pixels one pose explains and the other does not (a person differs from the memory at both).
        mended = cv2.countNonZero(differ[0] & (1 - differ[1]) & seen)
        broken = cv2.countNonZero(differ[1] & (1 - differ[0]) & seen)
        return mended < TURN_EXPLAINS * broken or mended == 0

    def _take_head_pose(self, prior: Pose, grey: np.ndarray) -> bool:
        """Turn the view to the head's pose (plus the learnt offset) without asking the image."""
        new = self._look_or_recentre(prior)
        if new is None:
            return False
        self._velocity = np.array(new) - np.array(self.pose)
        self.pose, self._prev_grey = new, grey
        self.view_turn = (float(self._velocity[0]), float(self._velocity[1]))
        self._still_frames = 0
        self._trusted += 1
        return True

    def _refine(self, pose: Pose, grey: np.ndarray, keep: np.ndarray) -> Pose:
        """Align the memory rendered at ``pose`` with the frame, every pixel of the room at once (ECC), twice.

        Only a correction of up to ``REFINE_PX`` is taken: along a bare edge ECC may slide anywhere.
        """
        start, self._refined = pose, False
        strong = self._turner.points >= UNSURE_POINTS * self.cfg.view_min_points
        for _ in range(2):
            if not self._look(pose):
                return start
            memory = self._memory_grey()
            seen = self._seen_in_view() & keep
            found = dense_shift(memory, grey, seen)
            if found is None:
                return start
            (dx, dy), self.match = found
            f = self._sphere.f
            pose = (pose[0] - dx / (f * max(np.cos(pose[1]), 0.3)), pose[1] - dy / f)
            if np.hypot(dx, dy) < 0.05:
                break
        if np.hypot(pose[0] - start[0], pose[1] - start[1]) * self._sphere.f > (STRONG_REFINE_PX if strong else REFINE_PX):
            return start
        self._refined = True
        return pose

    def update(self, rgb: np.ndarray, head: Pose | None = None) -> Person | None:
        """Compare with the long-term memory, then let the memory learn from this frame.

        ``head`` (azimuth, elevation) rad: where the head's servos say the camera looked, if known
        (used by the ``head`` camera motion model only).
        """
        if self.motion != "head":
            head = None
        person, self.person_mask = self.person_mask, None
        if self.canvas is None or self.foreground.shape != rgb.shape[:2]:
            self._start(rgb, head)
            return None
        grey = None if self._flat else ViewTurn.grey(rgb)
        # Where the person tracked last frame may be now (None: nobody tracked), made once for this frame.
        near = None if self._tracked is None else self._box_mask(self._tracked.bbox, rgb.shape[:2])
        if not self._follow_view(grey, person, head, near):
            return self._relearn(rgb, head)
        frame_p = None if self.unsure else self._frame_on_panorama(rgb)
        if frame_p is not None:
            self._seed(frame_p, near)
        background = self._render()
        seen = self._seen_in_view()
        # The light is judged away from the person tracked: close up, they are most of the view.
        self._follow_light(rgb, background, seen if near is None else seen & (1 - near))
        # Only what the memory has seen can differ from it (not seeded: an unsure frame, or near the person).
        fg = self._difference(rgb, background) & seen
        self.changed = self.changed & seen
        if self._changed_all_over(fg, near):
            # The whole view changed at once (a jump the turn did not explain, the light switched): start over.
            return self._relearn(rgb, head)
        if frame_p is None:
            # The view turned and the memory's place is in doubt: learn nothing from this frame, and report
            # only the person already tracked (a region that overlaps their last box), never a new one.
            self.unsure_frames += 1
            self.foreground = fg
            person = self._largest(fg)
            if person is None or self._tracked is None or _overlap(person.bbox, self._tracked.bbox) < KEEP_OVERLAP:
                self.foreground, self.person_mask = np.zeros_like(fg), None
                self._tracked = None
                return None
            self._tracked = person
            return person
        self.background = background
        self._frames += 1
        if self._frames % GHOST_CHECK_EVERY == 0:
            fg = self._clear_ghosts(rgb, background, fg, frame_p)
        self._learn(frame_p, fg)
        self.foreground = fg
        self._tracked = self._largest(fg)
        return self._tracked

    def _clear_ghosts(self, rgb: np.ndarray, background: np.ndarray, fg: np.ndarray,
                      frame_p: np.ndarray) -> np.ndarray:
        """Person-sized changed regions whose border has the memory's edges, not the frame's, are ghosts: the
        memory takes the frame there at once, and they leave the foreground (returned)."""
        n, labels, stats, _ = components(fg)
        big = [k for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] >= self.cfg.min_person_fraction * fg.size]
        if not big:
            return fg
        frame_edges = _edges(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
        memory_edges = _edges(cv2.cvtColor(cv2.convertScaleAbs(background), cv2.COLOR_RGB2GRAY))
        ghost = np.zeros_like(fg)
        for k in big:
            region = (labels == k).view(np.uint8)
            band = cv2.dilate(region, self._kernel, iterations=2) - cv2.erode(region, self._kernel, iterations=2)
            on_memory = cv2.mean(memory_edges, band)[0]
            if on_memory >= GHOST_MIN_EDGE and cv2.mean(frame_edges, band)[0] < GHOST_EDGE_RATIO * on_memory:
                ghost |= region
                self.ghosts += 1
        if not ghost.any():
            return fg
        mx, my, inside = self._panorama_maps()
        ghost_p = ghost if self._flat else cv2.remap(cv2.dilate(ghost, self._kernel), mx, my, cv2.INTER_NEAREST,
                                                     borderMode=cv2.BORDER_CONSTANT, borderValue=0) & inside
        take = ghost_p > 0
        self._region(self.canvas)[take] = frame_p[take]
        return fg & (1 - ghost)

    @staticmethod
    def _box_mask(bbox: list[float], shape: tuple[int, int]) -> np.ndarray:
        """1 inside a person's box [x, y, w, h] widened by ``PERSON_MARGIN`` of the image width (image pixels)."""
        h, w = shape
        x, y, bw, bh = bbox
        m = PERSON_MARGIN * w
        box = np.zeros((h, w), np.uint8)
        box[max(0, int(y - m)):min(h, int(np.ceil(y + bh + m))), max(0, int(x - m)):min(w, int(np.ceil(x + bw + m)))] = 1
        return box

    def _changed_all_over(self, fg: np.ndarray, near: np.ndarray | None) -> bool:
        """More than ``relearn_fraction`` of the view changed, and as much of it away from the person tracked.

        A person close to the camera fills most of the view; their change is not the room's, and a
        restart would take them into the memory (a ghost the size of the view once they move). With
        too little of the view beside the person to judge by, only a change of nearly all of it counts.
        """
        changed = cv2.countNonZero(fg)
        if changed <= self.cfg.relearn_fraction * fg.size:
            return False
        if near is None:
            return True
        away = 1 - near
        area = cv2.countNonZero(away)
        if area < RELEARN_AWAY_MIN * fg.size:
            return changed > RELEARN_ALL * fg.size
        return cv2.countNonZero(fg & away) > self.cfg.relearn_fraction * area

    def _difference(self, rgb: np.ndarray, background: np.ndarray) -> np.ndarray:
        """Pixels further than the threshold from every memory value around them (3x3: resampling, sub-pixel turns)."""
        # Frame and memory in the same reduced colours (paper Fig. 3 B; the frame as is with colour_levels off).
        rgb, bg = self.reduce(rgb), self.reduce(cv2.convertScaleAbs(background))
        lo, hi = cv2.erode(bg, self._kernel), cv2.dilate(bg, self._kernel)
        diff = cv2.max(cv2.subtract(lo, rgb), cv2.subtract(rgb, hi))
        r, g, b = cv2.split(diff)
        diff = cv2.max(cv2.max(r, g), b)
        if self.keep_stages:
            self.stages = {"reduced": rgb, "memory": bg, "difference": diff}
        _, fg = cv2.threshold(diff, self.cfg.difference_threshold, 1, cv2.THRESH_BINARY)
        self.changed = fg
        fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, self._kernel)   # speckle away
        return cv2.morphologyEx(fg, cv2.MORPH_CLOSE, self._kernel, iterations=2)  # close the body's gaps

    def _largest(self, fg: np.ndarray) -> Person | None:
        """The largest region of the foreground that can be a person (not a thin upright one inside the view),
        if it is big enough to be one."""
        n, labels, stats, centroids = components(fg)
        if n <= 1:
            return None
        area = stats[1:, cv2.CC_STAT_AREA].copy()
        x, w, h = stats[1:, cv2.CC_STAT_LEFT], stats[1:, cv2.CC_STAT_WIDTH], stats[1:, cv2.CC_STAT_HEIGHT]
        inside = (x > 0) & (x + w < fg.shape[1])
        area[inside & (w * THIN_REGION_RATIO < h)] = 0  # a room's edge misplaced by a few pixels, not a person
        best = 1 + int(np.argmax(area))
        x, y, w, h, a = (int(v) for v in stats[best])
        if area[best - 1] < self.cfg.min_person_fraction * fg.size:
            return None
        self.person_mask = (labels == best).view(np.uint8)
        cu, cv_ = centroids[best]
        return Person([float(x), float(y), float(w), float(h)], [float(cu) + 0.5, float(cv_) + 0.5], a)

    def _relearn(self, rgb: np.ndarray, head: Pose | None = None) -> None:
        """Start the memory over from this frame (nothing is reported for it)."""
        self.relearns += 1
        self._start(rgb, head)
        return None

    def _follow_light(self, rgb: np.ndarray, background: np.ndarray, seen: np.ndarray) -> None:
        """Global gain compensation: scale the memory by the median brightness ratio (a light switched).

        Only over what the memory has seen (``seen``, less the person's box): the unseen renders
        black, and its ratios once turned the whole memory white when a turn brought more unseen
        than seen into view; a person filling the view darkened it all.
        """
        sel = seen[::4, ::4].ravel() > 0
        if np.count_nonzero(sel) < MIN_SEEN_FOR_LIGHT * sel.size:
            return
        frame_s = cv2.cvtColor(rgb[::4, ::4], cv2.COLOR_RGB2GRAY).ravel()[sel].astype(np.float32) + 1.0
        bg_s = cv2.cvtColor(np.ascontiguousarray(background[::4, ::4]), cv2.COLOR_RGB2GRAY).ravel()[sel] + 1.0
        ratios = frame_s / bg_s
        gain = float(np.partition(ratios, len(ratios) // 2)[len(ratios) // 2])  # the median, in linear time
        if abs(gain - 1.0) > self.GAIN_DEADBAND:
            # A fixed view's memory is the image it renders to: scale it once.
            for image in (background,) if background is self.canvas else (background, self.canvas):
                image *= gain
                np.minimum(image, 255.0, out=image)

    def _learn(self, frame_p: np.ndarray, fg: np.ndarray) -> None:
        """Selective running average: rate ``background_rate`` on background, ``foreground_rate`` on people."""
        mx, my, inside = self._panorama_maps()
        fg_p = fg if self._flat else cv2.remap(fg, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                                               borderValue=1)
        region = self._region(self.canvas)
        rest = 1 - fg_p
        if not self._flat:  # a fixed view's memory is all inside the view
            rest &= inside
            fg_p = fg_p & inside
        cv2.accumulateWeighted(frame_p, region, self.cfg.background_rate, mask=rest)
        if self.cfg.foreground_rate > 0:
            cv2.accumulateWeighted(frame_p, region, self.cfg.foreground_rate, mask=fg_p)
