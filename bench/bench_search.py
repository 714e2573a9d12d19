"""Human search: time from the person's entry to centred, and the centring error in steady state.

Real processes (`hubot up --mode search`: CAN bridge, motion, sim with camera, sensing) on their
own loopback ports, one stack per seeded entry: the person appears `--enter-s` of sim time after
the sim starts (plus a seeded share of `--enter-spread-s`, so that entries meet the search at every
phase of its sweeps and turns), on a seeded side, outside the head camera's view at pan 0, walks to a seeded spot
(within +-55 deg, 1.1-1.6 m) and steps up to `--step-m` between gestures. Entry -> centred is
from the sim time at entry to the sim time when motion announces `person_centred` (checked
against the truth's centroid then); the steady-state error is the truth's person centroid minus
the image centre on frames where the person has stood still for 1.5 s, after centring.
Goals: found and centred within 10 s in 95 % of entries; steady-state error <= 8 px at 160x120.
Run: ``python bench/bench_search.py [--entries N] [--first-seed S] [--enter-spread-s S] [--in-process]``.
"""
from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import tempfile
import threading
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO), str(REPO / "tests")]

import numpy as np  # noqa: E402

from common.config import load_config  # noqa: E402
from common.keys import KeySpace  # noqa: E402
from common.zenoh_session import open_session  # noqa: E402
from helpers import Proc, free_port, stack_flags, wait_for  # noqa: E402
from bench.report import RESULTS_DIR, write_json  # noqa: E402

GOAL_S, GOAL_PX = 10.0, 8.0
STILL_S = 1.5          # steady state: the person has not moved for this long (sim s)
MOVING = ("absent", "walk", "step")
HOLD_S = 0.5           # centred: within GOAL_PX for this long


class Recorder:
    """Sim truth and motion events/state as they arrive, with the sim time current at each arrival."""

    def __init__(self, session, keys: KeySpace) -> None:
        self.lock = threading.Lock()
        self.truth: list[dict] = []
        self.events: list[tuple[float, dict]] = []   # (sim time at arrival, event)
        self.states: list[tuple[float, dict]] = []   # (sim time at arrival, coordination.search)
        self.sim_time_s = -1.0
        self.subs = [session.declare_subscriber(keys.sim_truth, self._on_truth),
                     session.declare_subscriber(keys.motion_events, self._on_event),
                     session.declare_subscriber(keys.motion_state, self._on_state)]

    def _on_truth(self, sample) -> None:
        t = json.loads(sample.payload.to_bytes())
        with self.lock:
            self.sim_time_s = t["sim_time_s"]
            if t.get("person") is not None:
                self.truth.append({"t": t["sim_time_s"], "person": t["person"], "pan": t["joints"].get("head_pan")})

    def _on_event(self, sample) -> None:
        e = json.loads(sample.payload.to_bytes())
        with self.lock:
            self.events.append((self.sim_time_s, e))

    def _on_state(self, sample) -> None:
        s = json.loads(sample.payload.to_bytes())
        with self.lock:
            self.states.append((self.sim_time_s, s.get("coordination", {}).get("search", {})))


def still_since(truth: list[dict], i: int) -> float:
    """How long (sim s) the person has stood at the place of truth frame i, not walking."""
    here = truth[i]["person"]["xy_m"]
    j = i
    while j > 0 and truth[j - 1]["person"]["xy_m"] == here and truth[j - 1]["person"]["state"] not in MOVING:
        j -= 1
    return truth[i]["t"] - truth[j]["t"]


def run_entry(seed: int, args: argparse.Namespace, tmp: Path) -> dict:
    zport, bport = free_port(), free_port()
    flags = stack_flags(zport, bport, tmp / f"seed{seed}")
    for s in entry_settings(seed, args):
        flags += ["--set", s]
    cfg = load_config(overrides=[f'zenoh.entry="tcp/127.0.0.1:{zport}"'], environ={})
    up = Proc("hubot up", ["-m", "hubot.cli", "up", *flags, "--mode", "search", "--log-dir", str(tmp / f"logs{seed}")])
    session = rec = None
    try:
        up.wait_line("all up", 180)
        session = open_session(cfg.zenoh)
        rec = Recorder(session, KeySpace(cfg.zenoh.prefix))
        wait_for(lambda: rec.sim_time_s >= 0, 30, "sim truth")
        up_at_s = rec.sim_time_s
        deadline_s = args.enter_s + args.timeout_s
        def done() -> bool:
            with rec.lock:
                truth = list(rec.truth)
            t_c = truly_centred(truth, args.enter_s)
            return rec.sim_time_s >= deadline_s or (t_c is not None and rec.sim_time_s >= t_c + args.steady_s)

        wait_for(done, (deadline_s + 60) * 3, "the person to be centred (or the run's deadline)", step_s=0.5)
        with rec.lock:
            truth, events, states = list(rec.truth), list(rec.events), list(rec.states)
    finally:
        if session is not None:
            for sub in (rec.subs if rec else []):
                sub.undeclare()
            session.close()
        up.interrupt(40)
        up.ensure_dead()
    return score(seed, args, up_at_s, truth, events, states)


def run_in_process(seed: int, args: argparse.Namespace) -> dict:
    """The same entry without processes: World frames, the sensing pipeline and SearchBehaviour in one loop.

    The head and the wheels follow the trajectory generator exactly (no servo lag, no bus; the base
    turns as the commanded wheels drive it); frames reach the behaviour one frame period after they
    are taken. For quick iterations on sensing and search.
    """
    import pybullet as p
    from common.camera import CameraModel
    from common.joints import JOINTS, WHEELS
    from common.messages import CameraFrame
    from motion_cpu.actuation.arbiter import Arbiter
    from motion_cpu.actuation.limiter import JointLimiter
    from motion_cpu.behaviour.base import BehaviourContext
    from motion_cpu.behaviour.search import SearchBehaviour
    from sensing_cpu.pipeline import SensingPipeline
    from sim.robot import SimRobot
    from sim.world import World

    cfg = load_config(overrides=entry_settings(seed, args), environ={})
    client = p.connect(p.DIRECT)
    try:
        robot = SimRobot(client)
        world = World(client, robot, cfg.sim, cfg.camera.hfov_deg)
        pipeline = SensingPipeline(cfg.sensing, cfg.ssga1, cfg.camera.hfov_deg)
        arbiter, period_s = Arbiter(), 1.0 / cfg.can.command_rate_hz
        limiter = JointLimiter(JOINTS + WHEELS, period_s)
        clock = {"t": 0.0, "pose": {"head_pan": 0.0, "head_tilt": 0.0}}
        events, states, truth = [], [], []
        ctx = BehaviourContext(arbiter, lambda: dict(clock["pose"]),
                               lambda kind, **d: events.append((clock["t"], {"type": kind, "detail": d})),
                               lambda: clock["t"])
        camera = CameraModel(cfg.camera.hfov_deg, cfg.segmentation.image_width_px, cfg.segmentation.image_height_px)
        search = SearchBehaviour(cfg.search, ctx, camera)
        search.enter(0.0)
        link = robot.link_index
        frame_period_s, next_frame_s, frame, pending = 1.0 / cfg.sim.camera_rate_hz, 0.0, 0, []
        end_s = args.enter_s + args.timeout_s
        while clock["t"] < end_s:
            cmd = limiter.step(arbiter(clock["t"]))
            clock["pose"] = {"head_pan": cmd["head_pan"], "head_tilt": cmd["head_tilt"]}
            for joint in ("head_pan", "head_tilt"):
                p.resetJointState(robot.body, link[f"{joint}_link"], cmd[joint], physicsClientId=client)
            robot.drive_base(period_s, np.array([cmd[w.name] for w in WHEELS]))  # the wheels as commanded
            clock["t"] += period_s
            if clock["t"] >= next_frame_s:
                next_frame_s += frame_period_s
                world.step(clock["t"])
                image, scene = world.render()
                # The camera's exact azimuth in the room (head pan on the base's yaw) and elevation.
                head = ((-(cmd["head_pan"] + robot.base_yaw_rad), cmd["head_tilt"]) if cfg.sensing.motion_model() == "head"
                        else None)
                human = (oracle(frame, clock["t"], scene["person"], image.shape) if args.oracle
                         else pipeline.process(CameraFrame(frame, clock["t"], image), head).human)
                frame += 1
                pending.append((clock["t"] + frame_period_s, human))
                truth.append({"t": clock["t"], "person": scene["person"], "pan": cmd["head_pan"]})
            while pending and pending[0][0] <= clock["t"]:
                search.on_human(pending.pop(0)[1])
            search.tick(clock["t"])
            if frame % 15 == 0:
                states.append((clock["t"], search.summary()))
            if frame % 30 == 0 and clock["t"] > args.enter_s:
                t_c = truly_centred(truth, args.enter_s)
                if t_c is not None and clock["t"] >= t_c + args.steady_s:
                    break
    finally:
        p.disconnect(client)
    return score(seed, args, 0.0, truth, events, states)


def oracle(frame: int, t_s: float, person: dict, shape: tuple[int, ...]):
    """A perfect human search: the truth centroid whenever 1 % of the image shows the person."""
    from common.messages import HumanObservation
    seen = person["centroid_px"] is not None and person["pixels"] >= 0.01 * shape[0] * shape[1]
    if not seen:
        return HumanObservation(frame=frame, stamp=t_s, detected=False)
    u, v = person["centroid_px"]
    # The box only has to change as a moving person's does (the servo ignores a frozen one).
    return HumanObservation(frame=frame, stamp=t_s, detected=True, bbox=[u - 10, v - 30, 20 + frame % 2, 60],
                            centroid=[u, v])


def entry_settings(seed: int, args: argparse.Namespace) -> list[str]:
    """The sim (and any --set) config of one seeded entry."""
    return ["sim.person_seeded_path=true", f"sim.seed={seed}", f"sim.person_enter_s={args.enter_s}",
            f"sim.person_step_max_m={args.step_m}", *args.set]


def score(seed: int, args: argparse.Namespace, up_at_s: float, truth: list[dict], events, states) -> dict:
    entry = next((r for r in truth if r["person"]["state"] != "absent"), None)
    start_side = None
    if entry is not None:
        start_side = "left" if entry["person"]["xy_m"][1] > 0 else "right"
    spot = next((r["person"] for r in truth if r["person"]["state"] not in MOVING), None)
    centred = next(((t, e) for t, e in events if e["type"] == "person_centred"), None)
    out = {"seed": seed, "sim_time_at_all_up_s": up_at_s, "entered_before_up": up_at_s > args.enter_s,
           "side": start_side, "spot_bearing_deg": None if spot is None else round(np.degrees(spot["bearing_rad"]), 1),
           "found_s": None, "centred_s": None, "truth_error_at_centred_px": None,
           "events": [e["type"] for _, e in events if e["type"] in ("person_found", "person_lost", "base_turn",
                                                                   "person_centred")]}
    found = next((t for t, e in events if e["type"] == "person_found" and t >= args.enter_s), None)
    if found is not None:
        out["found_s"] = round(found - args.enter_s, 2)
    if centred is not None:
        near = min(truth, key=lambda r: abs(r["t"] - centred[0]))
        c = near["person"]["centroid_px"]
        out["motion_centred_s"] = round(centred[0] - args.enter_s, 2)
        out["truth_error_at_centred_px"] = None if c is None else [round(c[0] - 80, 1), round(c[1] - 60, 1)]
    t_c = truly_centred(truth, args.enter_s)
    if t_c is not None:
        out["centred_s"] = round(t_c - args.enter_s, 2)
        standing = [r["person"]["centroid_px"] for i, r in enumerate(truth)
                    if r["t"] >= t_c and r["person"]["state"] not in MOVING and still_since(truth, i) >= STILL_S]
        steady = [c for c in standing if c is not None]
        out["steady_frames"] = len(standing)
        out["steady_out_of_view"] = len(standing) - len(steady)
        out["steady_du_px"] = [round(u - 80.0, 2) for u, _ in steady]
        out["steady_dv_px"] = [round(v - 60.0, 2) for _, v in steady]
        motion_err = [s["error_px"] for t, s in states if t >= t_c and s.get("phase") == "tracking" and s.get("error_px")]
        out["motion_error_px"] = motion_err
    return out


def truly_centred(truth: list[dict], after_s: float) -> float | None:
    """The first sim time after ``after_s`` from which the truth centroid stays within GOAL_PX (u and v) for
    HOLD_S: what a user sees as "the robot looks at me", whatever motion believes."""
    since = None
    for r in truth:
        c = r["person"]["centroid_px"]
        ok = r["t"] >= after_s and c is not None and abs(c[0] - 80.0) <= GOAL_PX and abs(c[1] - 60.0) <= GOAL_PX
        if not ok:
            since = None
            continue
        since = r["t"] if since is None else since
        if r["t"] - since >= HOLD_S:
            return since
    return None


def pct(values, q: float) -> float:
    return float(np.percentile(np.abs(np.asarray(values, dtype=float)), q)) if len(values) else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--entries", type=int, default=10, help="seeded entries (one stack each)")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--enter-s", type=float, default=12.0, help="sim time of the entry (s): after sensing is up")
    ap.add_argument("--enter-spread-s", type=float, default=0.0,
                    help="each entry's time is --enter-s plus a seeded draw from [0, this) (s): entries at "
                         "every phase of the search's sweeps and turns")
    ap.add_argument("--step-m", type=float, default=0.5, help="sim.person_step_max_m: steps between gestures")
    ap.add_argument("--steady-s", type=float, default=15.0, help="sim seconds observed after centring")
    ap.add_argument("--timeout-s", type=float, default=40.0, help="sim seconds after entry before giving up")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="more config for every process, e.g. sensing.camera_motion=image (repeatable)")
    ap.add_argument("--in-process", action="store_true",
                    help="no processes: World frames + sensing pipeline + search in one loop (fast, exact head)")
    ap.add_argument("--oracle", action="store_true",
                    help="with --in-process: the truth centroid instead of sensing's human search (search alone)")
    ap.add_argument("--quick", action="store_true", help="3 entries, shorter observation")
    args = ap.parse_args()
    if args.quick:
        args.entries, args.steady_s = 3, 8.0
    if args.in_process and args.enter_s == 12.0:
        args.enter_s = 3.0  # nothing to wait for without processes
    runs = []
    with tempfile.TemporaryDirectory(prefix="bench_search_") as tmp:
        for seed in range(args.first_seed, args.first_seed + args.entries):
            entry = argparse.Namespace(**vars(args))
            entry.enter_s = round(args.enter_s + random.Random(seed).uniform(0.0, args.enter_spread_s), 2)
            r = run_in_process(seed, entry) if args.in_process else run_entry(seed, entry, Path(tmp))
            r["enter_s"] = entry.enter_s
            runs.append(r)
            du = r.get("steady_du_px", [])
            print(f"seed {seed:3d}  enters at {entry.enter_s:5.2f} s from {r['side'] or '?':5s}  spot {r['spot_bearing_deg']!s:>6} deg  "
                  f"found {r['found_s']!s:>6} s  centred {r['centred_s']!s:>6} s  "
                  f"(motion said centred at {r.get('motion_centred_s')!s:>6} s, truth err then "
                  f"{r['truth_error_at_centred_px']})  steady |du| p50 {pct(du, 50):.1f} p95 {pct(du, 95):.1f} px, "
                  f"out of view {r.get('steady_out_of_view', 0)}/{r.get('steady_frames', 0)}  "
                  f"events {','.join(r['events'])}" + ("  (entered before all up)" if r["entered_before_up"] else ""),
                  flush=True)
    times = [r["centred_s"] if r["centred_s"] is not None else float("inf") for r in runs]
    du = [x for r in runs for x in r.get("steady_du_px", [])]
    dv = [x for r in runs for x in r.get("steady_dv_px", [])]
    norm = [float(np.hypot(a, b)) for r in runs for a, b in zip(r.get("steady_du_px", []), r.get("steady_dv_px", []))]
    within = sum(t <= GOAL_S for t in times) / len(times)
    finite = [t for t in times if np.isfinite(t)]
    summary = {
        "entries": len(runs), "sides": {s: sum(r["side"] == s for r in runs) for s in ("left", "right")},
        "centred_within_10s": within, "centred_s_median": statistics.median(times) if times else None,
        "centred_s_worst": max(times) if times else None, "never_centred": sum(not np.isfinite(t) for t in times),
        "steady_frames": len(du), "steady_du_px_p50": pct(du, 50), "steady_du_px_p95": pct(du, 95),
        "steady_dv_px_p50": pct(dv, 50), "steady_dv_px_p95": pct(dv, 95),
        "steady_norm_px_p50": pct(norm, 50), "steady_norm_px_p95": pct(norm, 95),
    }
    print(f"\nentries {len(runs)} ({summary['sides']['left']} from the left, {summary['sides']['right']} from the right)")
    print(f"entry -> centred: median {summary['centred_s_median']:.2f} s, worst {summary['centred_s_worst']:.2f} s, "
          f"within {GOAL_S:.0f} s: {within:.0%} (goal 95 %); never centred: {summary['never_centred']}"
          + (f"; finite worst {max(finite):.2f} s" if finite and len(finite) < len(times) else ""))
    print(f"steady-state error over {len(du)} frames (goal <= {GOAL_PX:.0f} px): "
          f"|du| p50 {summary['steady_du_px_p50']:.2f} p95 {summary['steady_du_px_p95']:.2f} px, "
          f"|dv| p50 {summary['steady_dv_px_p50']:.2f} p95 {summary['steady_dv_px_p95']:.2f} px, "
          f"norm p50 {summary['steady_norm_px_p50']:.2f} p95 {summary['steady_norm_px_p95']:.2f} px")
    name = "search_oracle.json" if args.in_process and args.oracle else (
        "search_in_process.json" if args.in_process else "search.json")
    # JSON has no infinity: an entry never centred is null.
    summary = {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in summary.items()}
    write_json(RESULTS_DIR / name, {"summary": summary, "args": vars(args), "runs": runs})
    return 0


if __name__ == "__main__":
    sys.exit(main())
