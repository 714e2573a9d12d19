"""Human search (paper: the first of the robot's three modes): sweep the head, turn the base, centre the person.

Phases: ``sweeping`` - the head visits dwell points over the pan range (zig-zagging through
the sweep tilts), staying ``dwell_s`` at each so sensing's background settles and a person
shows up; ``turning`` - after a full sweep found nobody, the base turns (the wheels,
velocity-commanded; ``turn_headings``: out and back home in turn, or ``base_turn_rad`` the
same way round each time), then a new sweep starts; ``tracking`` - a person is seen:
the head servo centres them and follows them as they move. Once centred the behaviour
suggests interaction (the coordinator follows only under ``auto``); lost for
``lost_timeout_s``, it first looks ``lost_dwell_s`` where the person was last seen, then
sweeps again from there; for ``no_turn_after_seen_s`` after a sighting a sweep that finds
nobody is followed by another sweep, not a base turn.
"""
from __future__ import annotations

import math
from typing import Any

from common.camera import CameraModel
from common.config.search import SearchConfig
from common.messages import HandSample, HumanObservation
from common.modes import BehaviourName
from motion_cpu.actuation.arbiter import Channel
from motion_cpu.behaviour.base import LOOK_HERE_FIRST, BehaviourContext, Suggestion
from motion_cpu.behaviour.head_servo import PAN, HeadServo

SWEEPING, TURNING, TRACKING = "sweeping", "turning", "tracking"
#: A dwell point is reached when the measured pose is this close (rad).
ARRIVED_RAD = 0.03
#: The head counts as at its pan limit this close to it (rad).
AT_LIMIT_RAD = 0.05


def sweep_points(cfg: SearchConfig) -> list[tuple[float, float]]:
    """Dwell points (pan, tilt) from the lowest pan to the highest, both ends included, tilts in turn."""
    n = max(1, math.ceil((PAN.upper_rad - PAN.lower_rad) / cfg.sweep_pan_step_rad - 1e-9))
    pans = [PAN.lower_rad + k * (PAN.upper_rad - PAN.lower_rad) / n for k in range(n + 1)]
    tilts = cfg.sweep_tilt_rad
    return [(pan, tilts[k % len(tilts)]) for k, pan in enumerate(pans)]


def turn_headings(cfg: SearchConfig, hfov_deg: float) -> list[float]:
    """Base headings (rad from home) the sweeps after the first face in turn; the list repeats.

    With ``return_home``: +a, 0, -a, 0, +2a, 0, -2a, 0, ... for a = ``base_turn_rad``, out to the
    first k*a at which the head's reach (pan range plus half the camera's view) closes the circle.
    Without it (or with no turns) there are no headings: every turn is ``base_turn_rad``.
    """
    a = cfg.base_turn_rad
    if not cfg.return_home or a == 0.0:
        return []
    reach = max(abs(PAN.lower_rad), PAN.upper_rad) + math.radians(hfov_deg) / 2
    furthest = max(1, math.ceil((math.pi - reach) / abs(a) - 1e-9))
    return [h for k in range(1, furthest + 1) for h in (k * a, 0.0, -k * a, 0.0)]


def turn_duration_s(cfg: SearchConfig, angle_rad: float | None = None) -> float:
    """Time at ``base_turn_wheel_rad_s`` for ``angle_rad`` (default ``base_turn_rad``) of base yaw."""
    yaw_rate = 2.0 * cfg.wheel_radius_m * cfg.base_turn_wheel_rad_s / cfg.wheel_track_m
    return abs(cfg.base_turn_rad if angle_rad is None else angle_rad) / yaw_rate


class SearchBehaviour:
    """Looks for a person and centres them; see the module docstring for the phases."""

    name = BehaviourName.SEARCH

    def __init__(self, cfg: SearchConfig, ctx: BehaviourContext, camera: CameraModel) -> None:
        """``camera``: the head camera at the size of the images sensing reports in."""
        self.cfg, self.ctx = cfg, ctx
        self.servo = HeadServo(cfg, camera, ctx.measured)
        self.points = sweep_points(cfg)
        self.phase = SWEEPING
        self.sweeps = 0          # full sweeps completed in this visit
        self.turns = 0
        self.found = 0
        self._order: list[int] = []
        self._point_started_s = 0.0
        self._arrived_s: float | None = None
        self._turn_until_s = 0.0
        self._active = False
        self._centred_said = False
        #: Where the head looked when the person was lost (pan, tilt): dwelt at first in the next sweep.
        self._look_first: tuple[float, float] | None = None
        self._seen_s: float | None = None  # when a person was last seen in this visit
        self._turn_rad = cfg.base_turn_rad  # the turn under way: an empty sweep's, or one toward a person
        self._reach_turn = False             # the turn under way brings a tracked person within reach
        self._beyond_reach_since: float | None = None
        self.reach_turns = 0
        self._headings = turn_headings(cfg, camera.hfov_deg)
        self._next_heading = 0             # index into _headings of the next empty-sweep turn
        self.heading_rad = 0.0             # base yaw from where this visit began (the turns' sum)

    # --- Behaviour protocol ---
    def enter(self, now_s: float, payload: Any = None) -> None:
        self._active = True
        self.sweeps = self.turns = 0
        self._next_heading, self.heading_rad = 0, 0.0
        self._look_first, self._seen_s = None, None
        self.servo.reset(now_s)
        self.ctx.arbiter.claim(self.name.value, Channel.HEAD, self._head_request)
        self._start_sweep(now_s)
        if payload == LOOK_HERE_FIRST:  # interaction lost the person the head faces: look here first
            self._seen_s = now_s
            self._look_first_here(now_s)

    def exit(self, now_s: float) -> None:
        self._active = False
        self.ctx.arbiter.release(self.name.value)
        self.phase = SWEEPING

    def on_hand(self, sample: HandSample) -> None:
        """Search does not use the glove."""

    def on_human(self, obs: HumanObservation) -> None:
        if self._active and self.phase != TURNING:
            self.servo.update(obs, self.ctx.clock())

    def tick(self, now_s: float) -> Suggestion | None:
        if not self._active:
            return None
        if self.phase == TRACKING:
            return self._tick_tracking(now_s)
        if self.phase == SWEEPING and self.servo.lost_for_s(now_s) <= self.cfg.lost_timeout_s:
            self.phase = TRACKING
            self.found += 1
            self._centred_said = False
            self.ctx.emit("person_found", error_px=self._error_list(), sweeps=self.sweeps)
            return self._tick_tracking(now_s)
        if self.phase == TURNING:
            if now_s >= self._turn_until_s:
                self.ctx.arbiter.release(self.name.value, (Channel.BASE,))
                self.heading_rad += self._turn_rad
                if self._reach_turn:  # the person is within the head's reach now: track on
                    self._reach_turn, self.phase, self._beyond_reach_since = False, TRACKING, None
                else:
                    self._start_sweep(now_s, beyond_home=True)
            return None
        self._tick_sweep(now_s)
        return None

    def summary(self) -> dict[str, Any]:
        return {"phase": self.phase, "error_px": self._error_list(),
                "centred": self._active and self.phase == TRACKING and self.servo.centred(self.ctx.clock()),
                "sweeps": self.sweeps, "turns": self.turns, "reach_turns": self.reach_turns,
                "heading_rad": round(self.heading_rad, 3), "found": self.found,
                "point": self._order[0] if self._order and self.phase == SWEEPING else None,
                "servo": self.servo.summary()}

    # --- phases ---
    def _tick_tracking(self, now_s: float) -> Suggestion | None:
        if self.servo.lost_for_s(now_s) > self.cfg.lost_timeout_s:
            self.ctx.emit("person_lost", lost_for_s=round(self.servo.lost_for_s(now_s), 2))
            self._seen_s = now_s - self.servo.lost_for_s(now_s)
            self.servo.reset(now_s)
            self._start_sweep(now_s)
            self._look_first_here(now_s)
            return None
        if self._beyond_reach(now_s):
            self._start_turn(now_s, math.copysign(self.cfg.reach_turn_rad, self._measured_pan()), reach=True)
            return None
        self.servo.pursue(now_s)  # a walking person out of sight: the head follows where they went
        if self.servo.centred(now_s):
            du, dv = self.servo.error_px or (0.0, 0.0)
            if not self._centred_said:
                self._centred_said = True
                self.ctx.emit("person_centred", error_px=[round(du, 2), round(dv, 2)])
            return Suggestion(BehaviourName.INTERACTION, reason=f"person centred ({du:+.1f}, {dv:+.1f}) px")
        return None

    def _start_sweep(self, now_s: float, beyond_home: bool = False) -> None:
        """Visit every dwell point once, starting at the one nearest to the head's current pan.

        ``beyond_home`` (a sweep after an empty sweep's turn away from home, with ``return_home``):
        only the points that look where the home sweep's points do not (the room direction
        heading + pan outside the pan range); the home sweep comes round again next.
        """
        self.phase = SWEEPING
        pan = self._measured_pan()
        order = list(range(len(self.points)))
        nearest = min(order, key=lambda k: abs(self.points[k][0] - pan))
        # To the nearer end first, then across to the far end: the one jump back is the shortest.
        middle = (len(order) - 1) / 2
        if nearest < middle or (nearest == middle and pan <= 0):
            order = order[nearest::-1] + order[nearest + 1:]
        else:
            order = order[nearest:] + order[:nearest][::-1]
        if beyond_home and self.cfg.return_home and abs(self.heading_rad) > 1e-6:
            away = [k for k in order
                    if not PAN.lower_rad <= math.remainder(self.heading_rad + self.points[k][0], 2 * math.pi) <= PAN.upper_rad]
            order = away or order
        self._order = order
        self._go_to_point(now_s)

    def _look_first_here(self, now_s: float) -> None:
        """Dwell ``lost_dwell_s`` where the head looks now before the sweep: a person just lost is most likely there."""
        m = self.ctx.measured()
        pan, tilt = m.get("head_pan"), m.get("head_tilt")
        if self.cfg.lost_dwell_s > 0 and pan is not None and tilt is not None and math.isfinite(pan) \
                and math.isfinite(tilt):
            self._look_first = (float(pan), float(tilt))
            self._go_to_point(now_s)

    def _target(self) -> tuple[float, float]:
        return self._look_first if self._look_first is not None else self.points[self._order[0]]

    def _go_to_point(self, now_s: float) -> None:
        pan, tilt = self._target()
        self.servo.aim(pan, tilt)
        self._point_started_s = now_s
        self._arrived_s = None

    def _tick_sweep(self, now_s: float) -> None:
        target = self._target()
        if self._arrived_s is None:
            m = self.ctx.measured()
            pan, tilt = m.get("head_pan"), m.get("head_tilt")
            close = (pan is not None and tilt is not None
                     and abs(pan - target[0]) <= ARRIVED_RAD and abs(tilt - target[1]) <= ARRIVED_RAD)
            if close or now_s - self._point_started_s >= self.cfg.move_timeout_s:
                self._arrived_s = now_s
            return
        if now_s - self._arrived_s < (self.cfg.lost_dwell_s if self._look_first is not None else self.cfg.dwell_s):
            return
        if self._look_first is not None:
            self._look_first = None
            self._go_to_point(now_s)
            return
        self._order.pop(0)
        if self._order:
            self._go_to_point(now_s)
            return
        self.sweeps += 1
        seen_lately = self._seen_s is not None and now_s - self._seen_s < self.cfg.no_turn_after_seen_s
        if self.cfg.base_turn_rad == 0.0 or seen_lately:
            self._start_sweep(now_s)
            return
        self._start_turn(now_s, self._empty_sweep_turn(), reach=False)

    def _empty_sweep_turn(self) -> float:
        """The turn to the next heading of ``turn_headings`` (a reach turn on the way is taken back too)."""
        if not self._headings:
            return self.cfg.base_turn_rad
        for _ in self._headings:  # the next heading the base is not already at
            target = self._headings[self._next_heading % len(self._headings)]
            self._next_heading += 1
            turn = math.remainder(target - self.heading_rad, 2 * math.pi)
            if abs(turn) > 1e-6:
                return turn
        return self.cfg.base_turn_rad

    def _beyond_reach(self, now_s: float) -> bool:
        """The head is at its pan limit and the person still further out, for ``reach_after_s``."""
        err, pan = self.servo.error_px, self._measured_pan()
        at_limit = pan >= PAN.upper_rad - AT_LIMIT_RAD or pan <= PAN.lower_rad + AT_LIMIT_RAD
        out = (self.cfg.reach_turn_rad > 0 and err is not None and at_limit
               and err[0] * -math.copysign(1.0, pan) > self.cfg.centred_px)  # u right; pan + is left
        if not out:
            self._beyond_reach_since = None
            return False
        if self._beyond_reach_since is None:
            self._beyond_reach_since = now_s
        return now_s - self._beyond_reach_since >= self.cfg.reach_after_s

    def _start_turn(self, now_s: float, angle_rad: float, reach: bool) -> None:
        """Turn the base on the spot by ``angle_rad`` (+ counter-clockwise); ``reach``: toward a tracked person."""
        self.phase = TURNING
        self.servo.forget_artefacts()
        self._turn_rad, self._reach_turn = angle_rad, reach
        self.turns += 1
        self.reach_turns += int(reach)
        duration = turn_duration_s(self.cfg, angle_rad)
        self._turn_until_s = now_s + duration
        self.ctx.arbiter.claim(self.name.value, Channel.BASE, self._base_request)
        self.ctx.emit("base_turn", angle_rad=round(angle_rad, 3), duration_s=round(duration, 2), sweeps=self.sweeps,
                      heading_rad=round(self.heading_rad + angle_rad, 3),
                      reason="toward the person, beyond the head's reach" if reach else "an empty sweep")

    # --- requests (called by the driver's thread) ---
    def _head_request(self, now_s: float) -> dict[str, float]:
        return self.servo.request(now_s)

    def _base_request(self, now_s: float) -> dict[str, float]:
        """Turning on the spot: + base_turn_rad (counter-clockwise) is the right wheel forward, the left back."""
        w = math.copysign(self.cfg.base_turn_wheel_rad_s, self._turn_rad)
        if self.phase != TURNING or now_s >= self._turn_until_s:
            w = 0.0
        return {"r_wheel": w, "l_wheel": -w}

    # --- helpers ---
    def _measured_pan(self) -> float:
        pan = self.ctx.measured().get("head_pan")
        if pan is None or not math.isfinite(pan):
            target = self.servo.target
            return target[0] if target else 0.0
        return float(pan)

    def _error_list(self) -> list[float] | None:
        err = self.servo.error_px
        return None if err is None else [round(err[0], 2), round(err[1], 2)]

