"""Config sections for the sensing CPU: camera source, human search, glove tracking (SSGA-1)."""
from __future__ import annotations

from dataclasses import dataclass

from common.config import _fields as f

CAMERA_KINDS = ("sim", "file", "device", "mcap")
CAMERA_MOTIONS = ("auto", "head", "fixed", "image")
#: The camera motion model ``auto`` picks for each kind of camera source.
AUTO_MOTION = {"sim": "head", "mcap": "image", "file": "fixed", "device": "fixed"}


@dataclass
class SensingConfig:
    """Which camera the sensing process reads, how it finds the person and the glove, how it publishes."""

    #: ``sim`` (frames from Zenoh), ``file:PATH`` (a video file), ``device:N`` (V4L2 camera).
    camera: str = "sim"
    #: For ``file:`` sources: play at the file's own frame rate (true) or as fast as possible.
    realtime: bool = True
    #: Publish debug overlay frames on hubot/sensing/debug.
    debug_overlay: bool = False
    #: Resize every frame to this size before processing (0 = keep what the source delivers).
    frame_width: int = 0
    frame_height: int = 0
    #: Human search, the glove's blob and SSGA-1 run on the frame reduced by a whole factor to at most
    #: this width (px; the paper's 160x120); the glove's centre is refined at full resolution (0: no reduction).
    process_width: int = 160
    #: No frame for this long: the camera is reported as not delivering (camera_ok=false).
    camera_timeout_s: float = 2.0
    # --- blue glove, HSV thresholds (OpenCV scale: H 0-179, S and V 0-255) ---
    #: Blue is hue ~120; the band is wide because shading and white balance move it.
    hue_min: int = 100
    hue_max: int = 130
    #: Low S/V floors keep the glove under -30 % light; grey and white stay out (S < 90).
    sat_min: int = 90
    val_min: int = 40
    # --- human search: long-term memory (background) and differential extraction ---
    #: Background learning rate per frame where nothing moves (~3 s time constant at 30 Hz).
    background_rate: float = 0.01
    #: Learning rate under the foreground: tiny, so a person who stands still stays found for minutes.
    foreground_rate: float = 0.0002
    #: Per-pixel difference (max over R, G, B, 0-255) that counts as "changed".
    difference_threshold: int = 30
    #: Colour reduction before the difference (paper Fig. 3 B): R, G, B each in this many levels, frame and
    #: memory alike (0 or 256 = off). 32 is no worse than off anywhere measured; 16 or fewer turn noise and fast
    #: head turns into phantoms (bench/bench_ablation_colour.py, docs/sensing.md).
    colour_levels: int = 32
    #: Smallest region taken for a person, as a fraction of the image area.
    min_person_fraction: float = 0.01
    #: More than this fraction changed at once (judged beside the person tracked): relearn the background.
    relearn_fraction: float = 0.6
    #: What moves the camera's view (docs/sensing.md, "Camera motion"): ``head`` (the robot head's servo
    #: pose, refined from the image), ``fixed`` (nothing: a webcam on a desk, a tripod; never a view turn),
    #: ``image`` (image-based view tracking, for a camera carried by hand), or ``auto``: ``head`` for
    #: the ``sim`` camera, ``image`` for ``mcap:`` (a recorded head camera), ``fixed`` for ``file:``
    #: and ``device:`` (on the robot, whose head camera is a ``device:``, set ``head``).
    camera_motion: str = "auto"
    #: The memory (all round in azimuth) extends this many image heights above and below the view (head tilt).
    tilt_memory_margin: float = 1.0
    #: Fewest room corners that must agree on the view's turn; fewer: the view is taken as still.
    view_min_points: int = 4
    #: A frame was taken this long before it came in: the head pose is looked up that far before its arrival
    #: (s; sim: 0, render and transport are within a millisecond of the pose's own delay; a V4L2 camera:
    #: its exposure and readout, often 0.03-0.06).
    head_pose_lag_s: float = 0.0
    # --- hand search ---
    #: Search for the glove only when a person is detected (false: in the whole image).
    hand_requires_person: bool = True
    #: Keep only glove-coloured pixels that differ from the long-term memory (static blue scenery drops out).
    glove_needs_motion: bool = True
    #: The search region is the person's box grown by this fraction of its size on every side.
    person_margin: float = 0.15
    #: Glove template radius range, as fractions of the image width (1.5 .. 20 px at 160 px).
    glove_radius_min: float = 0.01
    glove_radius_max: float = 0.125
    #: Best template score (inside fill minus ring fill) needed to report found=true.
    found_score: float = 0.45
    #: Fewest glove pixels in the best window, for a 160x120 image (scaled with the area); a whole glove at 1 m is ~200.
    found_min_pixels: int = 20
    # --- which blue blob is the glove (sensing_cpu/blue_tracks.py) ---
    #: Track every moving blue blob and take as the glove only one born on the person's region (false: any blob).
    glove_identity: bool = True
    #: Association radius between frames, for a 160x120 image (scaled with the width), on top of the blob's speed.
    track_gate_px: float = 6.0
    #: A blob unseen for this many frames is forgotten (a blob reappearing sooner inherits its label).
    track_keep_frames: int = 15
    #: Smallest blob tracked, for a 160x120 image (scaled with the area).
    track_min_pixels: int = 4

    def motion_model(self) -> str:
        """The camera motion model in force: ``camera_motion``, with ``auto`` resolved by the camera's kind."""
        if self.camera_motion != "auto":
            return self.camera_motion
        return AUTO_MOTION[self.camera.partition(":")[0]]

    def __post_init__(self) -> None:
        s = "sensing"
        f.text(s, "camera", self.camera)
        kind = self.camera.partition(":")[0]
        if kind not in CAMERA_KINDS or (kind != "sim" and ":" not in self.camera):
            f.fail(s, "camera", self.camera, "must be 'sim', 'file:PATH', 'mcap:PATH' or 'device:N'")
        if kind == "device" and not self.camera.partition(":")[2].isdigit():
            f.fail(s, "camera", self.camera, "device:N needs a camera number, e.g. device:0")
        if kind == "file" and not self.camera.partition(":")[2]:
            f.fail(s, "camera", self.camera, "file:PATH needs a path, e.g. file:walk.mp4")
        f.bool_(s, "realtime", self.realtime)
        f.bool_(s, "debug_overlay", self.debug_overlay)
        f.number(s, "frame_width", self.frame_width, lo=0, hi=1920, integer=True)
        f.number(s, "frame_height", self.frame_height, lo=0, hi=1080, integer=True)
        if (self.frame_width == 0) != (self.frame_height == 0):
            f.fail(s, "frame_width", self.frame_width, "frame_width and frame_height are both 0 or both set")
        f.number(s, "process_width", self.process_width, lo=0, hi=1920, integer=True)
        f.number(s, "camera_timeout_s", self.camera_timeout_s, lo=0.0, hi=60.0, lo_open=True)
        f.number(s, "hue_min", self.hue_min, lo=0, hi=179, integer=True)
        f.number(s, "hue_max", self.hue_max, lo=self.hue_min, hi=179, integer=True)
        f.number(s, "sat_min", self.sat_min, lo=0, hi=255, integer=True)
        f.number(s, "val_min", self.val_min, lo=0, hi=255, integer=True)
        f.number(s, "background_rate", self.background_rate, lo=0.0, hi=1.0, lo_open=True)
        f.number(s, "foreground_rate", self.foreground_rate, lo=0.0, hi=self.background_rate)
        f.number(s, "difference_threshold", self.difference_threshold, lo=1, hi=255, integer=True)
        f.number(s, "colour_levels", self.colour_levels, lo=0, hi=256, integer=True)
        if self.colour_levels == 1:
            f.fail(s, "colour_levels", self.colour_levels, "must be 0 or 256 (off) or 2..255 levels per channel")
        f.number(s, "min_person_fraction", self.min_person_fraction, lo=0.0, hi=1.0, lo_open=True)
        f.number(s, "relearn_fraction", self.relearn_fraction, lo=0.0, hi=1.0, lo_open=True)
        f.choice(s, "camera_motion", self.camera_motion, CAMERA_MOTIONS)
        f.number(s, "tilt_memory_margin", self.tilt_memory_margin, lo=0.0, hi=4.0)
        f.number(s, "view_min_points", self.view_min_points, lo=1, hi=1000, integer=True)
        f.number(s, "head_pose_lag_s", self.head_pose_lag_s, lo=0.0, hi=1.0)
        f.bool_(s, "hand_requires_person", self.hand_requires_person)
        f.bool_(s, "glove_needs_motion", self.glove_needs_motion)
        f.number(s, "person_margin", self.person_margin, lo=0.0, hi=2.0)
        f.number(s, "glove_radius_min", self.glove_radius_min, lo=0.0, hi=0.5, lo_open=True)
        f.number(s, "glove_radius_max", self.glove_radius_max, lo=self.glove_radius_min, hi=0.5)
        f.number(s, "found_score", self.found_score, lo=0.0, hi=1.0)
        f.number(s, "found_min_pixels", self.found_min_pixels, lo=1, hi=100000, integer=True)
        f.bool_(s, "glove_identity", self.glove_identity)
        f.number(s, "track_gate_px", self.track_gate_px, lo=0.0, hi=1000.0, lo_open=True)
        f.number(s, "track_keep_frames", self.track_keep_frames, lo=0, hi=10000, integer=True)
        f.number(s, "track_min_pixels", self.track_min_pixels, lo=1, hi=100000, integer=True)


@dataclass
class Ssga1Config:
    """SSGA-1, the glove template-matching GA (paper section 2.1)."""

    population: int = 120
    #: Fitness evaluations per frame, re-scoring the carried population included.
    evaluations_per_frame: int = 300
    #: Children made and scored together per steady-state step (numpy batch).
    batch: int = 60
    #: Adaptive mutation: sigma = sigma_min + sigma_scale * (f_best - f_parent), in pixels.
    sigma_min_px: float = 0.5
    sigma_scale_px: float = 8.0
    #: Fraction of each batch drawn fresh from glove-coloured pixels (finds a glove that jumped).
    immigrants: float = 0.2
    seed: int = 0

    def __post_init__(self) -> None:
        s = "ssga1"
        f.number(s, "population", self.population, lo=4, hi=10000, integer=True)
        f.number(s, "evaluations_per_frame", self.evaluations_per_frame, lo=1, hi=100000, integer=True)
        f.number(s, "batch", self.batch, lo=1, hi=10000, integer=True)
        f.number(s, "sigma_min_px", self.sigma_min_px, lo=0.0, hi=100.0)
        f.number(s, "sigma_scale_px", self.sigma_scale_px, lo=0.0, hi=1000.0)
        f.number(s, "immigrants", self.immigrants, lo=0.0, hi=1.0)
        f.number(s, "seed", self.seed, lo=0, integer=True)
