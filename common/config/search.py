"""Config section for human search and head visual servoing (``motion_cpu/behaviour/search.py``, ``head_servo.py``)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from common.config import _fields as f
from common.joints import BY_NAME


@dataclass
class SearchConfig:
    """How the robot looks for a person (head sweep, base turns) and keeps them centred in the image."""

    # --- the camera as the motion process sees it (its lens is [camera], pixels segmentation.image_width/height_px) ---
    #: From a frame's exposure to its observation reaching motion (s): the servo uses the head pose of that moment.
    frame_latency_s: float = 0.04
    # --- head visual servoing ---
    #: Centring error (px, either axis) within which the person counts as centred ...
    centred_px: float = 6.0
    #: ... for at least this long (s).
    centred_hold_s: float = 0.5
    #: No new head target for a smaller error (px): the head stays still, so sensing's background holds.
    deadband_px: float = 3.0
    #: Fraction of the measured angular error each new target corrects (1 = all of it; < 1 damps).
    gain: float = 0.85
    #: Weight of the newest centroid in the smoothed centroid (1 = no smoothing).
    smoothing: float = 0.6
    #: Frames taken while the head moved, or less than this long after it stopped, are not used (s).
    settle_s: float = 0.15
    #: The head counts as still when pan and tilt moved less than this over ``settle_s`` (rad).
    still_tolerance_rad: float = 0.004
    #: A walking person: each new head target leads their direction by their angular speed (from the
    #: sightings of the last second) times this (s; 0 = aim where they were): about one servo step,
    #: the move, the settle and the confirming frames.
    track_lead_s: float = 0.4
    #: A walking person who left the image is followed this long where their speed takes them, a
    #: head step at a time (s; 0 = the head waits where it looked last).
    pursue_s: float = 2.0
    #: A sighting counts only after this many usable frames in a row whose centroids each lie within
    #: ``jump_px`` of the one before (one-frame phantoms and jumps of the human search are ignored).
    confirm_frames: int = 3
    jump_px: float = 20.0
    #: A detection whose box has not changed by 0.5 px for this long is taken for an artefact of
    #: sensing's background memory (a person moves, if only their arms), not a person (s).
    stale_s: float = 3.0
    #: The direction of such an artefact is remembered this long (s; 0 = not at all): a box of about its
    #: size seen there again, after the head looked away and back, is passed over too. A base turn forgets.
    stale_memory_s: float = 20.0
    #: Where the person's centroid is held, as fractions of the image width and height from the top left.
    target_u_frac: float = 0.5
    target_v_frac: float = 0.5
    # --- sweep ---
    #: Pan spacing of the sweep's dwell points (rad); the sweep runs over the whole head_pan range.
    sweep_pan_step_rad: float = 0.6
    #: Tilt of the dwell points (rad), used in turn along the pan sweep (a zig-zag over the tilt range).
    sweep_tilt_rad: list[float] = field(default_factory=lambda: [0.0, -0.25])
    #: Time at each dwell point once the head is there (s): sensing relearns its background after a move.
    dwell_s: float = 0.6
    #: A dwell point not reached within this long is taken as reached (s; e.g. no joint states).
    move_timeout_s: float = 2.0
    #: A tracked person not seen for this long is lost: sweep again (s).
    lost_timeout_s: float = 2.5
    #: A person the head cannot centre because it is at its pan limit (still further out by more than
    #: ``centred_px`` for ``reach_after_s``) is brought within reach by turning the base this much
    #: toward them (rad; 0 = never), then tracked on.
    reach_turn_rad: float = 0.6
    reach_after_s: float = 1.0
    #: A lost person is looked for first where they were last seen, this long (s; 0 = off): longer
    #: than the pause between two gestures, when a person standing still shows nothing that moves.
    #: Off by default: sensing's phantoms are lost too, and the real-process bench got slower with
    #: 4 s (docs/benchmarks.md, "Human search").
    lost_dwell_s: float = 0.0
    #: No base turn for this long after a person was last seen (s; 0 = off): someone just lost is
    #: most likely within the head's reach, and a turn puts them behind the robot. Off by default,
    #: for the same reason.
    no_turn_after_seen_s: float = 0.0
    # --- base turns (after a full sweep finds nobody) ---
    #: Base turn after an empty sweep (rad, + is to the robot's left / counter-clockwise); 0 = never turn.
    base_turn_rad: float = math.pi / 2
    #: Every other sweep faces the heading this search began at (its home): the turns go out by
    #: ``base_turn_rad`` to one side, back home, out to the other side, back, each further until the
    #: head's reach has covered the whole circle. A partner robot is set down facing the people it
    #: serves. false: every turn is ``base_turn_rad`` the same way round.
    return_home: bool = True
    #: Wheel speed while turning (rad/s of each wheel, opposite on the two).
    base_turn_wheel_rad_s: float = 3.0
    #: Wheel radius and distance between the wheels (m), as in sim/urdf/hubot.urdf, for the turn's duration.
    wheel_radius_m: float = 0.06
    wheel_track_m: float = 0.34

    def __post_init__(self) -> None:
        s = "search"
        f.number(s, "frame_latency_s", self.frame_latency_s, lo=0.0, hi=2.0)
        f.number(s, "centred_px", self.centred_px, lo=0.0, lo_open=True, hi=1000.0)
        f.number(s, "centred_hold_s", self.centred_hold_s, lo=0.0, hi=60.0)
        f.number(s, "deadband_px", self.deadband_px, lo=0.0, hi=self.centred_px)
        f.number(s, "gain", self.gain, lo=0.0, lo_open=True, hi=1.0)
        f.number(s, "smoothing", self.smoothing, lo=0.0, lo_open=True, hi=1.0)
        f.number(s, "settle_s", self.settle_s, lo=0.0, hi=5.0)
        f.number(s, "still_tolerance_rad", self.still_tolerance_rad, lo=0.0, lo_open=True, hi=0.5)
        f.number(s, "track_lead_s", self.track_lead_s, lo=0.0, hi=5.0)
        f.number(s, "pursue_s", self.pursue_s, lo=0.0, hi=60.0)
        f.number(s, "confirm_frames", self.confirm_frames, lo=1, hi=100, integer=True)
        f.number(s, "jump_px", self.jump_px, lo=0.0, lo_open=True, hi=10000.0)
        f.number(s, "stale_s", self.stale_s, lo=0.1, hi=3600.0)
        f.number(s, "stale_memory_s", self.stale_memory_s, lo=0.0, hi=3600.0)
        f.number(s, "target_u_frac", self.target_u_frac, lo=0.0, hi=1.0)
        f.number(s, "target_v_frac", self.target_v_frac, lo=0.0, hi=1.0)
        f.number(s, "sweep_pan_step_rad", self.sweep_pan_step_rad, lo=0.05, hi=3.0)
        if (not isinstance(self.sweep_tilt_rad, list) or not self.sweep_tilt_rad
                or not all(isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t)
                           for t in self.sweep_tilt_rad)):
            f.fail(s, "sweep_tilt_rad", self.sweep_tilt_rad, "must be a non-empty list of tilt angles (rad)")
        tilt = BY_NAME["head_tilt"]
        for t in self.sweep_tilt_rad:
            if not tilt.lower_rad <= t <= tilt.upper_rad:
                f.fail(s, "sweep_tilt_rad", self.sweep_tilt_rad,
                       f"every tilt must be within head_tilt's range [{tilt.lower_rad}, {tilt.upper_rad}] rad")
        self.sweep_tilt_rad = [float(t) for t in self.sweep_tilt_rad]
        f.number(s, "dwell_s", self.dwell_s, lo=0.0, hi=60.0)
        f.number(s, "move_timeout_s", self.move_timeout_s, lo=0.1, hi=60.0)
        f.number(s, "lost_timeout_s", self.lost_timeout_s, lo=0.1, hi=600.0)
        f.number(s, "lost_dwell_s", self.lost_dwell_s, lo=0.0, hi=600.0)
        f.number(s, "reach_turn_rad", self.reach_turn_rad, lo=0.0, hi=math.pi)
        f.number(s, "reach_after_s", self.reach_after_s, lo=0.0, hi=60.0)
        f.number(s, "no_turn_after_seen_s", self.no_turn_after_seen_s, lo=0.0, hi=3600.0)
        f.number(s, "base_turn_rad", self.base_turn_rad, lo=-2 * math.pi, hi=2 * math.pi)
        f.bool_(s, "return_home", self.return_home)
        f.number(s, "base_turn_wheel_rad_s", self.base_turn_wheel_rad_s, lo=0.0, lo_open=True, hi=100.0)
        f.number(s, "wheel_radius_m", self.wheel_radius_m, lo=0.0, lo_open=True, hi=2.0)
        f.number(s, "wheel_track_m", self.wheel_track_m, lo=0.0, lo_open=True, hi=5.0)
