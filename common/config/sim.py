"""Config section for the PyBullet Hubot (``hubot-sim``)."""
from __future__ import annotations

from dataclasses import dataclass, field

from common.config import _fields as f

#: The library gestures of the sim person (their shapes are in sim/gesture_library.py, which checks it
#: has exactly these): data here, so validating the config needs nothing from sim/.
GESTURE_NAMES: tuple[str, ...] = ("circle_cw", "circle_ccw", "wave", "up_down", "figure_eight", "triangle", "square")


@dataclass
class SimConfig:
    """Physics stepping, truth publishing, the head camera and the scene of the simulation."""

    physics_rate_hz: float = 240.0
    #: Truth publication rate when the camera is off (with the camera: one truth per frame).
    truth_rate_hz: float = 30.0
    camera_rate_hz: float = 30.0
    #: The camera's image size (px); its field of view is [camera] hfov_deg.
    camera_width: int = 160
    camera_height: int = 120
    #: Publish camera frames at all (off for pure servo tests).
    camera_enabled: bool = True
    #: Seed of everything random in the scene (person, gestures).
    seed: int = 0
    # --- the scene (sim/world.py) ---
    #: Furniture and boxes around the room (colours that are not the glove's blue).
    clutter: bool = True
    #: A blue ball in the room, away from the person: a trap for a plain colour tracker.
    distractor: bool = False
    #: Image brightness factor applied after rendering (0.7 = -30 %, 1.3 = +30 %).
    brightness: float = 1.0
    # --- the simulated person ---
    person_enabled: bool = True
    #: Where the person stops: this far in front of the robot (m, along the robot's x).
    person_distance_m: float = 1.3
    #: The person enters from this far to the side (m; + is the robot's left) ...
    person_start_side_m: float = -2.2
    #: ... walking at this speed (m/s).
    person_walk_speed_m_s: float = 0.8
    #: Sim time at which the person appears at the side and starts walking in (s; absent before).
    person_enter_s: float = 0.0
    #: Seed the entry (side and place) and the spot walked to from ``seed`` (false: the fixed values above).
    person_seeded_path: bool = False
    #: Seeded entry: the person appears this far to the side (m, [min, max]), on a seeded side ...
    person_start_range_m: list[float] = field(default_factory=lambda: [1.8, 3.0])
    #: ... and walks to a spot at a seeded bearing from the robot (deg, + left; beyond +-30 the
    #: spot is outside the head camera's view at pan 0) ...
    person_bearing_range_deg: list[float] = field(default_factory=lambda: [-55.0, 55.0])
    #: ... and a seeded distance (m).
    person_distance_range_m: list[float] = field(default_factory=lambda: [1.1, 1.6])
    #: Between gestures the person steps up to this far sideways to a new place (m; 0 = stays put).
    person_step_max_m: float = 0.0
    #: Library gestures performed in turn (sim/gesture_library.py), then the CSV ones.
    gestures: list[str] = field(default_factory=lambda: ["circle_cw", "circle_ccw", "wave", "up_down",
                                                         "figure_eight", "triangle", "square"])
    #: User gesture files (x,y[,t] CSV, see docs/sensing.md); the file name is the gesture name.
    gesture_csv: list[str] = field(default_factory=list)
    #: Repetitions of each gesture before the next (each one seeded-varied in speed, size, place).
    gesture_repetitions: int = 1
    gesture_duration_s: float = 2.5
    #: Hand behind the back (out of view) between gestures (s).
    pause_s: float = 1.0
    #: Half-width of the hand plane that gesture coordinates +-1 map to (m).
    hand_plane_half_m: float = 0.22

    def __post_init__(self) -> None:
        s = "sim"
        f.number(s, "physics_rate_hz", self.physics_rate_hz, lo=50.0, hi=2000.0)
        f.number(s, "truth_rate_hz", self.truth_rate_hz, lo=1.0, hi=self.physics_rate_hz)
        f.number(s, "camera_rate_hz", self.camera_rate_hz, lo=1.0, hi=120.0)
        f.number(s, "camera_width", self.camera_width, lo=32, hi=1920, integer=True)
        f.number(s, "camera_height", self.camera_height, lo=24, hi=1080, integer=True)
        f.bool_(s, "camera_enabled", self.camera_enabled)
        f.number(s, "seed", self.seed, lo=0, integer=True)
        f.bool_(s, "clutter", self.clutter)
        f.bool_(s, "distractor", self.distractor)
        f.number(s, "brightness", self.brightness, lo=0.1, hi=3.0)
        f.bool_(s, "person_enabled", self.person_enabled)
        f.number(s, "person_distance_m", self.person_distance_m, lo=0.6, hi=4.0)
        f.number(s, "person_start_side_m", self.person_start_side_m, lo=-6.0, hi=6.0)
        f.number(s, "person_walk_speed_m_s", self.person_walk_speed_m_s, lo=0.05, hi=3.0)
        f.number(s, "person_enter_s", self.person_enter_s, lo=0.0, hi=3600.0)
        f.bool_(s, "person_seeded_path", self.person_seeded_path)
        _range(s, "person_start_range_m", self.person_start_range_m, 0.3, 6.0)
        _range(s, "person_bearing_range_deg", self.person_bearing_range_deg, -80.0, 80.0)
        _range(s, "person_distance_range_m", self.person_distance_range_m, 0.6, 4.0)
        f.number(s, "person_step_max_m", self.person_step_max_m, lo=0.0, hi=2.0)
        if not isinstance(self.gestures, list) or not all(isinstance(g, str) for g in self.gestures):
            f.fail(s, "gestures", self.gestures, "must be a list of gesture names")
        for g in self.gestures:
            f.choice(s, "gestures", g, GESTURE_NAMES)
        if not isinstance(self.gesture_csv, list) or not all(isinstance(g, str) and g for g in self.gesture_csv):
            f.fail(s, "gesture_csv", self.gesture_csv, "must be a list of CSV file paths")
        if not self.gestures and not self.gesture_csv:
            f.fail(s, "gestures", self.gestures, "at least one gesture (or a gesture_csv file) is needed")
        f.number(s, "gesture_repetitions", self.gesture_repetitions, lo=1, hi=100, integer=True)
        f.number(s, "gesture_duration_s", self.gesture_duration_s, lo=0.3, hi=60.0)
        f.number(s, "pause_s", self.pause_s, lo=0.0, hi=60.0)
        f.number(s, "hand_plane_half_m", self.hand_plane_half_m, lo=0.05, hi=0.5)


def _range(section: str, key: str, value: object, lo: float, hi: float) -> None:
    """Check a [min, max] pair of numbers within [lo, hi]."""
    ok = (isinstance(value, list) and len(value) == 2
          and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value))
    if not ok or not lo <= value[0] <= value[1] <= hi:
        f.fail(section, key, value, f"must be [min, max] with {lo} <= min <= max <= {hi}")
