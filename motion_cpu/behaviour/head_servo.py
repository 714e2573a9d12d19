"""Head visual servoing: turn the pan-tilt head so the person's centroid sits at the image centre.

Each usable observation gives an absolute head target: the head pose when the frame was taken
(the measured pose ``frame_latency_s`` before it arrived) plus the angle of the centroid's
ray in the camera. Because the target is absolute, a stale frame repeats the same target
instead of adding another correction, so the latency does not make the head oscillate.
Frames taken while the head moved (or just after) are not used: the image is of an unknown
pose and sensing's differential extraction is blind then. A sighting counts after
``confirm_frames`` consistent frames, so one-frame phantoms do not move the head, and a box
unchanged for ``stale_s`` (a left-over of sensing's memory) is no person; nor, for
``stale_memory_s``, is a frozen box of about its size in its direction when the head comes back
to it (the sweep found the same left-over again and again). A walking person is led: each target
adds their angular speed (the directions of the last second's sightings) times ``track_lead_s``;
and once they have left the image, the head follows where that speed takes them for
``pursue_s``, a step at a time, still between steps so that sensing can see. Signs (URDF):
pan + turns the camera to the robot's left, tilt + looks down; image u grows right, v down.
"""
from __future__ import annotations

import math
import threading
from collections import deque
from typing import Callable, Mapping

import numpy as np

from common.camera import CameraModel
from common.config.search import SearchConfig
from common.joints import BY_NAME
from common.messages import HumanObservation

PAN, TILT = BY_NAME["head_pan"], BY_NAME["head_tilt"]
#: Pose history kept for the latency look-up (s).
HISTORY_S = 3.0
#: ``centred`` needs a usable sighting at most this old (s): a person who left the view is not centred.
SEEN_RECENTLY_S = 0.5
#: The person's angular speed is taken over the sightings of this last stretch (s) ...
SPEED_WINDOW_S = 1.0
#: ... spanning at least this long (s);
SPEED_MIN_SPAN_S = 0.2
#: slower than this is standing (rad/s: noise, a gesture's sway), faster is capped at the second figure.
SPEED_WALKING_RAD_S, SPEED_CAP_RAD_S = 0.1, 1.5
#: A pursuit step is taken when the person has been out of sight this long since the head last aimed (s).
PURSUE_STEP_S = 0.8
#: Pursued only if last seen this close to the image's edge they walked toward (share of the width):
#: someone who vanished mid-image stopped (a still person fades from the human search) or was hidden.
PURSUE_EDGE_SHARE = 0.25
#: A box is the remembered artefact's when its direction is this close (rad, pan and tilt) ...
STALE_NEAR_RAD = 0.08
#: ... and its width and height are within this share of the artefact's.
STALE_SIZE_SHARE = 0.2

Measured = Callable[[], Mapping[str, float | None]]


class HeadServo:
    """Person centroid (pixels) in, head_pan/head_tilt targets out; thread-safe (Zenoh, driver, tick threads)."""

    def __init__(self, cfg: SearchConfig, camera: CameraModel, measured: Measured) -> None:
        self.cfg, self.camera = cfg, camera
        self.width_px, self.height_px = camera.width_px, camera.height_px
        self.focal_px = camera.focal_px
        self._measured = measured
        self._lock = threading.Lock()
        self._poses: deque[tuple[float, float, float]] = deque()
        self._target: tuple[float, float] | None = None
        self._smoothed: tuple[float, float] | None = None
        self._error: tuple[float, float] | None = None
        self._last_seen_s: float | None = None
        self._centred_since_s: float | None = None
        self._ignore_before_s = -math.inf
        self._previous_px: tuple[float, float] | None = None
        self._streak = 0
        self._box: tuple[list[float], float] | None = None  # (box, since when it has not changed)
        #: Artefacts seen: (pan, tilt) of their direction, their box's (w, h), remembered until (s).
        self._artefacts: list[tuple[float, float, float, float, float]] = []
        #: The person's direction (pan, tilt of the head looking at them) at each used sighting's time.
        self._sightings: deque[tuple[float, float, float]] = deque()
        self._aimed_s = -math.inf  # when the head was last given a target toward the person
        self._last_u_px: float | None = None  # the last used sighting's centroid column
        self.used = 0
        self.stale = 0
        self.unconfirmed = 0
        self.skipped_moving = 0
        self.retargets = 0
        self.pursuit_steps = 0

    # --- pose history ---
    def note_pose(self, now_s: float) -> tuple[float, float] | None:
        """Record the measured head pose now (``request`` does this every command period)."""
        m = self._measured()
        pan, tilt = m.get("head_pan"), m.get("head_tilt")
        if pan is None or tilt is None or not (math.isfinite(pan) and math.isfinite(tilt)):
            return None
        with self._lock:
            if not self._poses or now_s > self._poses[-1][0]:
                self._poses.append((now_s, float(pan), float(tilt)))
            while self._poses and self._poses[0][0] < now_s - HISTORY_S:
                self._poses.popleft()
        return float(pan), float(tilt)

    def _pose_at(self, t_s: float) -> tuple[float, float] | None:
        """The measured pose at ``t_s`` (linear between samples; the nearest sample outside them)."""
        if not self._poses:
            return None
        prev = None
        for sample in self._poses:
            if sample[0] >= t_s:
                if prev is None:
                    return sample[1], sample[2]
                f = (t_s - prev[0]) / max(sample[0] - prev[0], 1e-9)
                return prev[1] + f * (sample[1] - prev[1]), prev[2] + f * (sample[2] - prev[2])
            prev = sample
        return prev[1], prev[2]

    def _still_at(self, t_s: float) -> bool:
        """True if the head moved less than ``still_tolerance_rad`` over [t - settle_s, t]."""
        lo = t_s - self.cfg.settle_s
        window = [(p, q) for (t, p, q) in self._poses if lo <= t <= t_s]
        for edge in (lo, t_s):
            pose = self._pose_at(edge)
            if pose is not None:
                window.append(pose)
        if not window:
            return True
        pans, tilts = [p for p, _ in window], [q for _, q in window]
        tol = self.cfg.still_tolerance_rad
        return max(pans) - min(pans) <= tol and max(tilts) - min(tilts) <= tol

    # --- geometry ---
    def pixel_to_pose(self, u_px: float, v_px: float, pan_rad: float, tilt_rad: float) -> tuple[float, float]:
        """The head pose whose optical axis goes through pixel (u, v) of a frame taken at (pan, tilt)."""
        # Centroids are continuous (pixel j spans [j, j+1)), the camera model's pixel j is centred at j.
        right, down, forward = self.camera.rays(np.array([u_px - 0.5, v_px - 0.5]))
        # The ray in the head's camera frame (x forward, y left, z up).
        x, y, z = float(forward), -float(right), -float(down)
        # Tilt (about y, + looks down), then pan (about z, + to the left) to the head's base frame.
        ct, st = math.cos(tilt_rad), math.sin(tilt_rad)
        x, z = ct * x + st * z, -st * x + ct * z
        cp, sp = math.cos(pan_rad), math.sin(pan_rad)
        x, y = cp * x - sp * y, sp * x + cp * y
        return math.atan2(y, x), math.atan2(-z, math.hypot(x, y))

    @property
    def aim_px(self) -> tuple[float, float]:
        """The pixel the person is held at."""
        return self.cfg.target_u_frac * self.width_px, self.cfg.target_v_frac * self.height_px

    # --- the servo ---
    def reset(self, now_s: float, hold_off_s: float = 0.0) -> None:
        """Forget the person and the target (the head holds where it is); ignore frames for ``hold_off_s``."""
        with self._lock:
            self._target = None
            self._smoothed = None
            self._error = None
            self._last_seen_s = None
            self._centred_since_s = None
            self._ignore_before_s = now_s + hold_off_s
            self._previous_px, self._streak = None, 0
            self._sightings.clear()

    def update(self, obs: HumanObservation, now_s: float) -> None:
        """One observation, arriving at ``now_s``: maybe a new head target."""
        self.note_pose(now_s)
        taken_s = now_s - self.cfg.frame_latency_s
        with self._lock:
            if not obs.detected or obs.centroid is None:
                self._previous_px, self._streak = None, 0
                return
            if taken_s < self._ignore_before_s:
                return
            if self._is_stale(obs, now_s):
                self.stale += 1
                self._remember_artefact(obs, taken_s, now_s)
                self._previous_px, self._streak = None, 0
                return
            if self._is_known_artefact(obs, taken_s, now_s):
                self.stale += 1
                self._previous_px, self._streak = None, 0
                return
            if not self._still_at(taken_s):
                self.skipped_moving += 1
                self._previous_px, self._streak = None, 0
                return
            u, v = float(obs.centroid[0]), float(obs.centroid[1])
            previous, self._previous_px = self._previous_px, (u, v)
            near = previous is not None and math.hypot(u - previous[0], v - previous[1]) <= self.cfg.jump_px
            self._streak = self._streak + 1 if near else 1
            if self._streak < self.cfg.confirm_frames:
                self.unconfirmed += 1
                return
            pose = self._pose_at(taken_s)
            if pose is None:  # no joint states yet: aim from the last target (or straight ahead)
                pose = self._target or (0.0, 0.0)
            if self._smoothed is None:
                self._smoothed = (u, v)
            else:
                a = self.cfg.smoothing
                self._smoothed = (a * u + (1 - a) * self._smoothed[0], a * v + (1 - a) * self._smoothed[1])
            su, sv = self._smoothed
            au, av = self.aim_px
            self._error = (su - au, sv - av)
            self._last_seen_s = now_s
            self.used += 1
            self._last_u_px = u
            self._note_sighting(taken_s, self.pixel_to_pose(u, v, *pose))
            if max(abs(self._error[0]), abs(self._error[1])) <= self.cfg.centred_px:
                if self._centred_since_s is None:
                    self._centred_since_s = now_s
            else:
                self._centred_since_s = None
            if self._target is not None and max(abs(self._error[0]), abs(self._error[1])) <= self.cfg.deadband_px:
                return
            # The pose that looks at the (smoothed) centroid, seen from where the head was at the frame.
            want_pan, want_tilt = self.pixel_to_pose(su + (self.width_px / 2.0 - au),
                                                     sv + (self.height_px / 2.0 - av), *pose)
            g = self.cfg.gain
            lead = self._walking_speed() * self.cfg.track_lead_s
            self._target = (PAN.clamp(pose[0] + g * (want_pan - pose[0]) + lead),
                            TILT.clamp(pose[1] + g * (want_tilt - pose[1])))
            self._aimed_s = now_s
            self.retargets += 1
            # The head will move: the smoothed centroid belongs to the old view, and frames taken
            # before now are of that view too (they would only repeat this target).
            self._smoothed = None
            self._ignore_before_s = now_s
            self._previous_px, self._streak = None, 0

    def _note_sighting(self, taken_s: float, direction: tuple[float, float]) -> None:
        self._sightings.append((taken_s, *direction))
        while self._sightings and self._sightings[0][0] < taken_s - SPEED_WINDOW_S:
            self._sightings.popleft()

    def _walking_speed(self) -> float:
        """The person's pan speed over the last second's sightings (rad/s, + to the left); 0 if standing."""
        if len(self._sightings) < 2 or self._sightings[-1][0] - self._sightings[0][0] < SPEED_MIN_SPAN_S:
            return 0.0
        t = [s[0] for s in self._sightings]
        pan = [s[1] for s in self._sightings]
        tm, pm = sum(t) / len(t), sum(pan) / len(pan)
        speed = sum((a - tm) * (b - pm) for a, b in zip(t, pan)) / sum((a - tm) ** 2 for a in t)  # least squares
        return 0.0 if abs(speed) < SPEED_WALKING_RAD_S else max(-SPEED_CAP_RAD_S, min(SPEED_CAP_RAD_S, speed))

    def pursue(self, now_s: float) -> bool:
        """A walking person out of sight: aim where their speed has taken them (one step); True if it aimed.

        Only someone last seen near the image's edge they walked toward (``PURSUE_EDGE_SHARE``) left
        the image. A step is taken once they have been unseen for ``PURSUE_STEP_S`` since the head
        last aimed (and no sighting is being confirmed), only for ``pursue_s`` after the last
        sighting; the head is still between steps, so that sensing sees and the servo can use the frames.
        """
        with self._lock:
            if (self.cfg.pursue_s <= 0 or self._last_seen_s is None or not self._sightings
                    or now_s - self._last_seen_s > self.cfg.pursue_s
                    or now_s - max(self._last_seen_s, self._aimed_s) < PURSUE_STEP_S
                    or self._streak > 0):  # a sighting is being confirmed: look on
                return False
            speed = self._walking_speed()
            edge_px = PURSUE_EDGE_SHARE * self.width_px  # pan + (left) is toward u = 0
            if speed == 0.0 or self._last_u_px is None or \
                    (self._last_u_px > edge_px if speed > 0 else self._last_u_px < self.width_px - edge_px):
                return False
            seen_s, pan, _ = self._sightings[-1]
            want = PAN.clamp(pan + speed * (now_s - seen_s + self.cfg.track_lead_s))
            if self._target is not None and abs(want - self._target[0]) < 1e-3:
                return False  # at the pan limit already
            self._target = (want, self._target[1] if self._target is not None else 0.0)
            self._aimed_s = now_s
            self._ignore_before_s = now_s
            self._smoothed, self._previous_px, self._streak = None, None, 0
            self.pursuit_steps += 1
            return True

    def _is_stale(self, obs: HumanObservation, now_s: float) -> bool:
        """True when the detected box has stood unchanged (within 0.5 px) for ``stale_s``."""
        box = [float(x) for x in obs.bbox] if obs.bbox is not None else list(obs.centroid)
        if self._box is None or any(abs(a - b) > 0.5 for a, b in zip(box, self._box[0])):
            self._box = (box, now_s)
            return False
        return now_s - self._box[1] >= self.cfg.stale_s

    def _direction(self, obs: HumanObservation, taken_s: float) -> tuple[float, float] | None:
        pose = self._pose_at(taken_s)
        return None if pose is None else self.pixel_to_pose(float(obs.centroid[0]), float(obs.centroid[1]), *pose)

    def _remember_artefact(self, obs: HumanObservation, taken_s: float, now_s: float) -> None:
        """Keep the direction and size of a box gone stale (once per artefact) for ``stale_memory_s``."""
        self._artefacts = [a for a in self._artefacts if a[4] > now_s]
        if self.cfg.stale_memory_s <= 0 or obs.bbox is None:
            return
        direction = self._direction(obs, taken_s)
        if direction is not None and not self._matches_artefact(direction, obs.bbox):
            self._artefacts.append((*direction, float(obs.bbox[2]), float(obs.bbox[3]), now_s + self.cfg.stale_memory_s))

    def _is_known_artefact(self, obs: HumanObservation, taken_s: float, now_s: float) -> bool:
        """A box as it was the frame before (frozen), of about a remembered artefact's size, in its direction."""
        self._artefacts = [a for a in self._artefacts if a[4] > now_s]
        if not self._artefacts or obs.bbox is None or self._box is None or self._box[1] >= now_s:
            return False  # nothing remembered, or the box just changed: what moves is not a left-over
        direction = self._direction(obs, taken_s)
        return direction is not None and self._matches_artefact(direction, obs.bbox)

    def _matches_artefact(self, direction: tuple[float, float], bbox: list[float]) -> bool:
        """A remembered artefact within ``STALE_NEAR_RAD`` of ``direction`` and of about this box's size."""
        w, h = float(bbox[2]), float(bbox[3])
        return any(abs(direction[0] - pan) <= STALE_NEAR_RAD and abs(direction[1] - tilt) <= STALE_NEAR_RAD
                   and abs(w - aw) <= STALE_SIZE_SHARE * aw and abs(h - ah) <= STALE_SIZE_SHARE * ah
                   for pan, tilt, aw, ah, _ in self._artefacts)

    def forget_artefacts(self) -> None:
        """The base turned: remembered directions (artefacts', the walking person's) no longer point where they did."""
        with self._lock:
            self._artefacts.clear()
            self._sightings.clear()

    def request(self, now_s: float) -> dict[str, float]:
        """The head channel's wanted pose (for the arbiter); records the measured pose on the way."""
        pose = self.note_pose(now_s)
        with self._lock:
            if self._target is None:
                self._target = pose if pose is not None else (0.0, 0.0)
            return {"head_pan": self._target[0], "head_tilt": self._target[1]}

    def aim(self, pan_rad: float, tilt_rad: float) -> None:
        """Set the head target directly (the search sweep between person sightings)."""
        with self._lock:
            self._target = (PAN.clamp(pan_rad), TILT.clamp(tilt_rad))

    def centred(self, now_s: float) -> bool:
        """The centring error has been within ``centred_px`` for ``centred_hold_s``, the person seen just now."""
        with self._lock:
            return (self._centred_since_s is not None and now_s - self._centred_since_s >= self.cfg.centred_hold_s
                    and self._last_seen_s is not None and now_s - self._last_seen_s <= SEEN_RECENTLY_S)

    def lost_for_s(self, now_s: float) -> float:
        """Time since the person was last seen in a usable frame (inf if never since the last reset)."""
        with self._lock:
            return math.inf if self._last_seen_s is None else max(0.0, now_s - self._last_seen_s)

    @property
    def error_px(self) -> tuple[float, float] | None:
        """The last centring error (u, v) in pixels (centroid minus aim point; u right, v down)."""
        with self._lock:
            return self._error

    @property
    def target(self) -> tuple[float, float] | None:
        with self._lock:
            return self._target

    def summary(self) -> dict[str, object]:
        err = self.error_px
        return {"error_px": None if err is None else [round(err[0], 2), round(err[1], 2)],
                "target_rad": None if self.target is None else [round(x, 4) for x in self.target],
                "used": self.used, "skipped_moving": self.skipped_moving, "unconfirmed": self.unconfirmed, "stale": self.stale,
                "artefacts": len(self._artefacts),
                "retargets": self.retargets, "pursuit_steps": self.pursuit_steps}
