"""Config sections for the motion CPU's learning core: segmentation, FSNN, SOM, SSGA-2.

Every default is explained in ``docs/learning.md``.
"""
from __future__ import annotations

from dataclasses import dataclass

from common.config import _fields as f


@dataclass
class SegmentationConfig:
    """When a stream of hand observations is a gesture (``hubot/sensing/hand``)."""

    #: Hand speed (px/s) above which the hand counts as moving.
    move_speed_px_s: float = 30.0
    #: The speed is the displacement over this window (s), which averages out pixel noise.
    speed_window_s: float = 0.2
    #: Hand slower than ``move_speed_px_s`` (or out of view) this long ends a gesture (s).
    rest_s: float = 0.4
    #: A gesture shorter than this is dropped (s); the measured duration includes up to one
    #: speed window at each end.
    min_duration_s: float = 0.8
    #: A gesture whose bounding box diagonal is smaller than this is dropped (px).
    min_extent_px: float = 15.0
    #: A gesture is cut (and emitted) when it grows longer than this (s).
    max_duration_s: float = 10.0
    #: Time going back by at least this much (s) means the camera source restarted: start afresh.
    restart_jump_s: float = 1.0
    #: Image size the pixel coordinates refer to.
    image_width_px: int = 160
    image_height_px: int = 120

    def __post_init__(self) -> None:
        s = "segmentation"
        f.number(s, "move_speed_px_s", self.move_speed_px_s, lo=0.0, lo_open=True)
        f.number(s, "speed_window_s", self.speed_window_s, lo=0.0, lo_open=True, hi=5.0)
        f.number(s, "rest_s", self.rest_s, lo=0.0, lo_open=True, hi=60.0)
        f.number(s, "min_duration_s", self.min_duration_s, lo=0.0, hi=60.0)
        f.number(s, "min_extent_px", self.min_extent_px, lo=0.0)
        f.number(s, "max_duration_s", self.max_duration_s, lo=0.1, hi=600.0)
        if self.max_duration_s <= self.min_duration_s:
            f.fail(s, "max_duration_s", self.max_duration_s, f"must be > min_duration_s ({self.min_duration_s})")
        f.number(s, "restart_jump_s", self.restart_jump_s, lo=0.0, lo_open=True, hi=3600.0)
        f.number(s, "image_width_px", self.image_width_px, lo=8, hi=10000, integer=True)
        f.number(s, "image_height_px", self.image_height_px, lo=8, hi=10000, integer=True)


@dataclass
class FsnnConfig:
    """The fuzzy spiking neural network, eq. (1)-(4), and what it is fed."""

    #: Neurons per side: grid x grid neurons tile the image (the paper: 5x5 = 25).
    grid: int = 5
    #: Width of the Gaussian membership, eq. (3), in pixels (about one grid step at 160x120).
    sigma_px: float = 24.0
    #: Firing threshold q_i of eq. (2), the same for every neuron.
    threshold: float = 0.7
    #: Decay of the synaptic term, eq. (1).
    gamma_syn: float = 0.3
    #: Decay of the refractory term, eq. (1).
    gamma_ref: float = 0.5
    #: Refractory drop R after a spike, eq. (1).
    refractory_r: float = 0.5
    #: Discount rate gamma^wgt of the Hebbian rule, eq. (4), per step. 0.99 keeps a gesture's
    #: length in memory (0.99^96 ~ 0.38 over its 96 resampled steps; 0.9 forgot within ~10 steps).
    gamma_wgt: float = 0.99
    #: Learning rate xi^wgt of the Hebbian rule, eq. (4); 0 switches eq. 4 off (the weights stay 0).
    #: Measured: the weights add nothing to recognition at any rate (bench/bench_ablation_eq4.py).
    xi_wgt: float = 0.1
    #: Each gesture is centred and scaled so its larger half-extent is this fraction of the image.
    normalise_extent: float = 0.4
    #: The hand path is smoothed by a centred moving average over this many frames (1 = not smoothed).
    smooth_frames: int = 3
    #: The FSNN is fed this many points evenly spaced by arc length per gesture, one per step,
    #: so the hand's speed profile does not change the spikes (0 = the frames as they came).
    resample_points: int = 96
    #: The encoding averages views_per_axis^2 copies of the gesture shifted against the grid by
    #: up to +-view_span_cells of a cell (1 = the gesture alone).
    views_per_axis: int = 4
    view_span_cells: float = 0.25
    #: Decay per step of the spike trace the transition encoding reads.
    trace_decay: float = 0.86
    #: Weight of the transition-direction part of the encoding against the spike counts.
    flow_weight: float = 0.5

    def __post_init__(self) -> None:
        s = "fsnn"
        f.number(s, "grid", self.grid, lo=2, hi=32, integer=True)
        f.number(s, "sigma_px", self.sigma_px, lo=0.0, lo_open=True)
        f.number(s, "threshold", self.threshold, lo=0.0, lo_open=True, hi=1.0)
        for key in ("gamma_syn", "gamma_ref", "gamma_wgt", "trace_decay"):
            value = getattr(self, key)
            f.number(s, key, value, lo=0.0, lo_open=True)
            if value >= 1.0:
                f.fail(s, key, value, "must be < 1.0 and > 0.0")
        f.number(s, "refractory_r", self.refractory_r, lo=0.0, lo_open=True)
        f.number(s, "xi_wgt", self.xi_wgt, lo=0.0)
        f.number(s, "flow_weight", self.flow_weight, lo=0.0)
        f.number(s, "normalise_extent", self.normalise_extent, lo=0.0, lo_open=True, hi=0.5)
        f.number(s, "smooth_frames", self.smooth_frames, lo=1, hi=100, integer=True)
        f.number(s, "resample_points", self.resample_points, lo=0, hi=10000, integer=True)
        if 0 < self.resample_points < 8:
            f.fail(s, "resample_points", self.resample_points, "must be 0 (off) or >= 8")
        f.number(s, "views_per_axis", self.views_per_axis, lo=1, hi=16, integer=True)
        f.number(s, "view_span_cells", self.view_span_cells, lo=0.0, hi=0.5)


@dataclass
class SomConfig:
    """The self-organising map that clusters gestures, and the knowledge base file."""

    #: Map nodes, one per gesture class (the paper: 10). A class met when every node is taken
    #: overwrites the least used node, so this must exceed the gestures the robot will meet.
    nodes: int = 32
    #: Learning rate of one online update after a trial, at least: a node's n-th gesture moves it
    #: by 1/n while that is larger, so a node is the mean of its first repetitions.
    online_rate: float = 0.2
    #: Quantisation error above which a gesture is new (encodings are unit vectors). Measured on
    #: the development set: repetitions at most ~0.3 from their node, other gestures >= ~0.4.
    novelty_threshold: float = 0.35
    #: Interaction answers a gesture with its nearest node's motion when the quantisation error
    #: is at most this; above it the gesture is novel (under ``auto``: an imitation trial).
    #: Development set: known gestures <= 0.27 from their node, never-learned ones >= 0.42. Live
    #: auto demo (one repetition per gesture): known repeats <= 0.39, a never-learned circle_cw
    #: 0.66-0.73 from circle_ccw's node (answered with it at the earlier 0.8, so never learned).
    answer_threshold: float = 0.5
    #: Knowledge base file inside the motion data directory.
    knowledge_file: str = "knowledge.db"
    #: Largest export `hubot kb import` reads (MB, 10^6 bytes); a larger file, device or pipe is
    #: refused before it fills memory. An export is ~0.3 MB of maps (32 nodes) plus ~2 kB per trial:
    #: 64 MB holds some 30,000 trials.
    knowledge_import_max_mb: float = 64.0

    def __post_init__(self) -> None:
        s = "som"
        f.number(s, "knowledge_import_max_mb", self.knowledge_import_max_mb, lo=0.0, lo_open=True, hi=100000.0)
        f.number(s, "nodes", self.nodes, lo=1, hi=1000, integer=True)
        f.number(s, "online_rate", self.online_rate, lo=0.0, lo_open=True, hi=1.0)
        f.number(s, "novelty_threshold", self.novelty_threshold, lo=0.0, lo_open=True, hi=2.0)
        f.number(s, "answer_threshold", self.answer_threshold, lo=self.novelty_threshold, hi=2.0)
        f.text(s, "knowledge_file", self.knowledge_file)
        if "/" in self.knowledge_file or "\\" in self.knowledge_file:
            f.fail(s, "knowledge_file", self.knowledge_file, "must be a bare file name (it lives in motion.data_dir)")


FIT_TO_LIMITS = ("shrink", "slow")
TARGET_MAPPINGS = ("reach", "square")


@dataclass
class Ssga2Config:
    """SSGA-2, the arm-trajectory GA, eq. (5)-(7), and the hand-path -> target mapping."""

    population: int = 200
    evaluations: int = 5000
    #: m, the number of intermediate configurations of a trajectory (Fig. 6); with
    #: ``follow_gesture`` the fewest, and 1/(m-1) of a gesture's length and duration the longest gap.
    intermediate_points: int = 10
    #: Choose m from the gesture (its turning points, length and duration) and time each
    #: configuration as the demonstration passed it; false: m evenly by arc length, untimed.
    follow_gesture: bool = True
    #: The most configurations a gesture may get.
    max_points: int = 40
    #: The hand path is smoothed by a centred moving average over this many frames before its points are
    #: chosen (1 = not smoothed): the tracker's jitter, enlarged into the reach, would ask the joints for
    #: accelerations the person's hand never made.
    smooth_frames: int = 3
    #: Turning points are kept where the path leaves a straight chord by more than this
    #: fraction of its extent (Douglas-Peucker).
    shape_tolerance: float = 0.03
    #: eta^T of eq. (7), weight of the joint-motion term f_d (rad^-2 m).
    eta: float = 0.05
    #: beta^I of eq. (6): std of the Gaussian noise of the initial population (rad, every joint).
    init_noise_rad: float = 0.3
    #: Mutation step (rad) for the best and the worst fitness in the population (adaptive mutation).
    mutation_min_rad: float = 0.005
    mutation_max_rad: float = 0.3
    #: Share of the evaluation budget spent by the GA (initial population + steady-state loop)
    #: before the local search takes over; the initial population is at most half of it. 0.1:
    #: at equal evaluations the evolution beat local search from random starts on no family of
    #: targets (``bench/bench_ablation_ga.py``), and 0.1 plans as well as 0.2 in ~15-25 % less time.
    ga_share: float = 0.1
    #: The GA phase's share when SSGA-2 starts from a node's best trajectory (eq. 6, a warm start): the
    #: initial population is already near a solution, and the local search finishes it (what it saves:
    #: ``bench/bench_repetition.py``, docs/benchmarks.md, "The trial loop").
    warm_ga_share: float = 0.05
    #: Share of the initial draws taken uniformly within the joint limits instead of around
    #: theta^INIT (eq. 6) and kept out of the evolution: a pool of local-search starts in the other
    #: elbow and yaw branches (``bench/bench_ablation_ga.py``: without it, paths far from the neutral
    #: pose ended up to 145 mm off; with it, on their targets). 0: the paper's eq. 6 alone.
    init_uniform_share: float = 0.5
    #: Of the ``local_starts``, this many come from that pool (at most local_starts - 1; 0: no pool).
    uniform_starts: int = 2
    #: Offspring evaluated per numpy batch.
    batch: int = 50
    #: Individuals (the best distinct ones) the local search starts from, all in one batch; the
    #: next ones while the hand is off a target and the budget lasts.
    local_starts: int = 4
    #: At most this many damped Gauss-Newton iterations (each one step from every start).
    local_iterations: int = 20
    #: Rounds of local search, each from the next ``local_starts`` distinct individuals (the best
    #: result wins), before the search may stop with every configuration on its target.
    local_rounds: int = 1
    #: At most this many rounds in all: a path partly out of reach never has every configuration on
    #: its target, and further rounds from ever poorer starts used the whole budget for nothing.
    max_local_rounds: int = 3
    #: Target plane: x (m, forward of the base origin) of the vertical plane the hand path maps into.
    target_plane_x_m: float = 0.22
    #: Height (m) of the centre of the mapped path, and its lateral offset from the shoulder (m, outward).
    target_center_z_m: float = 0.62
    target_center_out_m: float = 0.08
    #: How the hand path maps into the plane. "reach" (default): each gesture is centred in the arm's
    #: reachable region in the plane (computed from the kinematics and joint limits,
    #: ``motion_cpu/planning/reach.py``) at ``reach_gain`` times the scale that fits the whole image
    #: into that region, and scaled down where it would not fit ``reach_margin_m`` inside. "square":
    #: the image onto a fixed square of half-size ``target_half_size_m`` around the centre above (the
    #: old mapping; gestures come out small).
    target_mapping: str = "reach"
    #: "reach": a gesture's size against the whole image fitted into the reach. 1.5 draws a gesture
    #: across a third of the image's width about 23 cm across, a whole-image one across the reach.
    reach_gain: float = 1.5
    #: "reach": every mapped point stays this far (m) inside the reachable region (away from the
    #: stretched-out arm and the joint limits).
    reach_margin_m: float = 0.05
    #: "square": half-size (m) of the square region the image maps onto (the image's larger side).
    target_half_size_m: float = 0.12
    #: A gesture too fast for the arm at its mapped size and tempo (the arm would fall behind the
    #: person by more than ``timing_tolerance``): "shrink" plans it smaller, down to ``min_scale``, so
    #: it keeps the person's tempo and shape; "slow" keeps the size and plays it later where it must.
    #: Either way the player keeps every joint within its limits (docs/learning.md).
    fit_to_limits: str = "shrink"
    min_scale: float = 0.3
    #: The robot draws every gesture at least this big across (cm; the larger side of its box in the plane):
    #: "reach" maps a gesture small in the image up to it, and "shrink" stops there, so time gives way.
    min_size_cm: float = 21.0
    #: A gesture too fast for the arm where it was mapped is moved within reach to where the joints'
    #: levers keep the person's tempo best, if that is closer to it (``motion_cpu/planning/placement.py``).
    place_for_tempo: bool = True
    #: The player times each motion against the joints' speed and acceleration limits, tracking the
    #: person's clock (``motion_cpu/planning/timing.py``, TOPP-RA). "shrink" plans smaller while the
    #: arm would fall behind the person by more than this share of the gesture's duration.
    timing_tolerance: float = 0.07

    def __post_init__(self) -> None:
        s = "ssga2"
        f.choice(s, "fit_to_limits", self.fit_to_limits, FIT_TO_LIMITS)
        f.number(s, "min_scale", self.min_scale, lo=0.05, hi=1.0)
        f.number(s, "min_size_cm", self.min_size_cm, lo=0.0, hi=100.0)
        f.bool_(s, "place_for_tempo", self.place_for_tempo)
        f.number(s, "timing_tolerance", self.timing_tolerance, lo=0.0, hi=1.0)
        f.number(s, "population", self.population, lo=4, hi=100000, integer=True)
        f.number(s, "evaluations", self.evaluations, lo=1, hi=10_000_000, integer=True)
        f.number(s, "intermediate_points", self.intermediate_points, lo=2, hi=1000, integer=True)
        f.bool_(s, "follow_gesture", self.follow_gesture)
        f.number(s, "max_points", self.max_points, lo=self.intermediate_points, hi=1000, integer=True)
        f.number(s, "shape_tolerance", self.shape_tolerance, lo=0.0, lo_open=True, hi=1.0)
        f.number(s, "smooth_frames", self.smooth_frames, lo=1, hi=100, integer=True)
        f.number(s, "eta", self.eta, lo=0.0)
        f.number(s, "init_noise_rad", self.init_noise_rad, lo=0.0, hi=3.2)
        f.number(s, "mutation_min_rad", self.mutation_min_rad, lo=0.0, lo_open=True, hi=3.2)
        f.number(s, "mutation_max_rad", self.mutation_max_rad, lo=0.0, lo_open=True, hi=3.2)
        if self.mutation_max_rad < self.mutation_min_rad:
            f.fail(s, "mutation_max_rad", self.mutation_max_rad, f"must be >= mutation_min_rad ({self.mutation_min_rad})")
        f.number(s, "ga_share", self.ga_share, lo=0.0, hi=1.0)
        f.number(s, "warm_ga_share", self.warm_ga_share, lo=0.0, hi=1.0)
        f.number(s, "batch", self.batch, lo=1, hi=100000, integer=True)
        f.number(s, "local_starts", self.local_starts, lo=1, hi=1000, integer=True)
        f.number(s, "local_iterations", self.local_iterations, lo=0, hi=100000, integer=True)
        f.number(s, "local_rounds", self.local_rounds, lo=1, hi=1000, integer=True)
        f.number(s, "max_local_rounds", self.max_local_rounds, lo=1, hi=1000, integer=True)
        if self.max_local_rounds < self.local_rounds:
            f.fail(s, "max_local_rounds", self.max_local_rounds, f"must be >= local_rounds ({self.local_rounds})")
        f.number(s, "init_uniform_share", self.init_uniform_share, lo=0.0, hi=1.0)
        f.number(s, "uniform_starts", self.uniform_starts, lo=0, hi=1000, integer=True)
        f.number(s, "target_plane_x_m", self.target_plane_x_m, lo=0.0, lo_open=True, hi=0.38)
        f.number(s, "target_center_z_m", self.target_center_z_m, lo=0.0, hi=2.0)
        f.number(s, "target_center_out_m", self.target_center_out_m, lo=-0.3, hi=0.38)
        f.number(s, "target_half_size_m", self.target_half_size_m, lo=0.0, lo_open=True, hi=0.3)
        f.choice(s, "target_mapping", self.target_mapping, TARGET_MAPPINGS)
        f.number(s, "reach_gain", self.reach_gain, lo=0.0, lo_open=True, hi=10.0)
        f.number(s, "reach_margin_m", self.reach_margin_m, lo=0.0, hi=0.2)
