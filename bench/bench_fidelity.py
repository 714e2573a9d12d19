"""Benchmark: reproduction fidelity of every library gesture (and CSV gestures), both arms, before and after.

Run ``python -m bench.bench_fidelity [GESTURE.csv ...]`` (or ``--quick``; ``--stack`` runs every
library gesture through the real processes instead: imitation on the right arm, on the left arm,
and answers on the other arm; it prints the reports' Figs. 9-10 figures,
``bench/results/fidelity_stack.json``). For each gesture and
arm: the glove path as the camera sees it -> SSGA-2 targets -> plan -> the clip the player
plays (configuration i at times_s[i], linear in joint space between them) sampled at 100 Hz
-> forward kinematics -> :func:`evaluation.fidelity.compare_paths` against the glove path.
"before": m = 10 configurations evenly by arc length, spread evenly over the gesture's
duration; "after": m and the times chosen from the gesture (``Ssga2Config.follow_gesture``).
"limited": as the robot plays it: mapped into the arm's reach, planned within the joint limits
(``motion_cpu.planning.fit``: smaller where the gesture is too fast for the arm at that size; the
planned size and the hand's extent in cm are printed), timed against the limits as the player does
(``motion_cpu.planning.timing``, TOPP-RA) and streamed at 100 Hz through the actuator path's
trajectory generator (``motion_cpu.actuation.limiter.JointLimiter``: the joint table's
velocity, acceleration and jerk limits), as the servos will be commanded. Each gesture is shown at the
library's even phase speed and with a varied speed profile (the hand speeding up and
slowing down, +-40 %). Writes ``bench/results/fidelity.json``.
"""
from __future__ import annotations

import argparse
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from common.config.learning import Ssga2Config  # noqa: E402
from evaluation.fidelity import compare_paths  # noqa: E402
from evaluation.playback import commanded  # noqa: E402
from evaluation.synthetic_gestures import plane_to_image  # noqa: E402
from motion_cpu.planning.clip import Clip  # noqa: E402
from motion_cpu.planning import kinematics, ssga2  # noqa: E402
from motion_cpu.learning.learner import plan_trial  # noqa: E402
from motion_cpu.planning.reach import plane_extent_m  # noqa: E402
from motion_cpu.planning.timing import time_clip  # noqa: E402
from motion_cpu.planning.targets import gesture_targets, image_path_to_targets  # noqa: E402
from sim.gesture_library import GESTURE_NAMES, generate, load_csv  # noqa: E402
from bench.report import write_json  # noqa: E402

RESULTS = ROOT / "bench" / "results" / "fidelity.json"
RATE_HZ = 30.0
PLAYBACK_HZ = 100.0
DURATION_S = 2.5
#: The camera image the glove paths are drawn in (``plane_to_image``'s default).
IMAGE_SIZE = (160, 120)


def demonstration(path_xy: np.ndarray, warp: float, duration_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A glove path in pixels and its sample times; ``warp`` > 0 varies the hand's speed along the path.

    With ``duration_s`` the gesture is a person's arm motion of that duration instead: it starts
    and ends at rest and moves with a minimum-jerk speed profile (10 s^3 - 15 s^4 + 6 s^5 of the
    path's length at time fraction s), as human reaching and drawing motions do.
    """
    n = len(path_xy)
    phase = np.arange(n) / (n - 1)
    if duration_s is not None:
        tau = np.linspace(0.0, 1.0, 4 * n)
        progress = 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5
        t = np.interp(phase, progress, tau) * duration_s
        keep = np.concatenate([[True], np.diff(t) > 1e-6])
        return plane_to_image(path_xy[keep]), t[keep]
    # Time as a smooth, increasing function of the path's phase: speed varies by about +-warp.
    t = (phase + warp / (2 * np.pi) * np.sin(2 * np.pi * phase)) * (n - 1) / RATE_HZ
    return plane_to_image(path_xy), t


def extent_cm(xyz: np.ndarray) -> float:
    """The hand path's size: the larger side of its box in the target plane (y, z), in cm."""
    return plane_extent_m(xyz) * 100.0


def reproduce(uv: np.ndarray, t: np.ndarray, arm: str, stage: str, seed: int
              ) -> tuple[np.ndarray, np.ndarray, int, float, float]:
    """The robot hand path (k, 3) and its times (k,) as the player would play the plan; m; the planned size;
    how far (cm) the plan was moved within reach to keep the tempo."""
    cfg = Ssga2Config()
    duration = float(t[-1] - t[0])
    scale = 1.0
    if stage == "before":
        targets = image_path_to_targets(uv, arm, 10, config=replace(cfg, intermediate_points=10))
        res = ssga2.plan(targets, arm, seed=seed, config=cfg)
        clip = Clip.spread(arm, res.trajectory_rad, duration)
        clip = Clip(arm, clip.trajectory_rad, clip.times_s, smoothing_s=0.0)
    else:
        targets, times = gesture_targets(uv, t, arm, config=cfg)

        def plan_for(goal, warm):
            return ssga2.plan(goal, arm, seed=seed, config=cfg, times_s=times, initial=warm)
        if stage == "after":  # as planned: the timed configurations, linear between them
            res = plan_for(targets, None)
            clip = Clip(arm, res.trajectory_rad, res.times_s, smoothing_s=0.0)
        else:  # as played: planned as a trial plans (fitted to the joint limits), timed as the player does, limited
            res, scale, _ = plan_trial(cfg, IMAGE_SIZE, uv, t, arm, None, None, None, seed)
            clip = time_clip(Clip(arm, res.trajectory_rad, res.times_s)).clip
            clip = clip.slowed(clip.slowdown_for_limits())
    ts = np.arange(0.0, clip.duration_s + 1e-9, 1.0 / PLAYBACK_HZ)
    q = np.array([clip.at(x) for x in ts])
    if stage == "limited":
        q = commanded(arm, q, 1.0 / PLAYBACK_HZ)
    moved_cm = 100.0 * getattr(res.fit, "moved_m", 0.0) if stage == "limited" else 0.0
    return kinematics.forward(arm, q), ts, len(res.trajectory_rad), scale, moved_cm


def gestures(csv_paths: list[str], quick: bool) -> list[tuple[str, np.ndarray]]:
    """(name, path in the person's plane) for the library (and the CSV files given)."""
    n = int(round(DURATION_S * RATE_HZ))
    names = GESTURE_NAMES[:3] if quick else GESTURE_NAMES
    out = [(name, np.vstack([generate(name, duration_s=DURATION_S, rate_hz=RATE_HZ),
                             generate(name, duration_s=DURATION_S, rate_hz=RATE_HZ)[:1]]))
           for name in names]  # closed shapes end where they began
    for p in csv_paths:
        out.append((Path(p).stem, load_csv(p, rate_hz=RATE_HZ)))
    assert all(len(path) >= 2 for _, path in out) and n > 0
    return out


#: The stack runs: (demo mode, whose knowledge base: the arm that learned it, extra settings). Imitation
#: on each arm reproduces the very gesture it was shown; the answers replay the right arm's learned
#: motions mirrored onto the left arm, against a later repetition of the gesture.
#: The sim person's pause between gestures in the stack runs (s): as a person waits for the robot to finish
#: (the sim's default 1.0 s paces gestures faster than the arm plays a late one, and the next gesture replaces
#: a waiting one: it is skipped, and its row missing).
PERSON_WAITS_S = 2.5
STACK_RUNS = (
    ("imitation", "right", ["--set", "motion.imitation_arm=right"]),
    ("imitation", "left", ["--set", "motion.imitation_arm=left"]),
    ("interaction", "right", ["--set", "behaviour.answer_policy=other_arm"]),
)


def stack(gesture_names: list[str], duration_s: float, seed: int, keep: Path | None = None) -> dict:
    """Every gesture through the real stack: ``hubot demo`` (CAN bridge, motion, sim, sensing) in imitation
    on the right arm and on the left (each reproduces what it learns), then in interaction on the right
    arm's knowledge base with every answer on the other arm (the left hand, mirrored back); each report's
    Figs. 9-10 figures. With ``keep`` the demos' reports, recordings and knowledge bases are left there."""
    import json
    import subprocess
    import tempfile

    rows = []
    with tempfile.TemporaryDirectory(prefix="hubot-fidelity-") as scratch:
        tmp = Path(keep) if keep is not None else Path(scratch)
        for mode, kb_arm, extra in STACK_RUNS:
            out = tmp / (f"{mode}-{kb_arm}" if mode == "imitation" else mode)
            cmd = [sys.executable, "-m", "hubot.cli", "demo", "--plain", *([] if keep else ["--no-record"]),
                   "--mode", mode, "--gestures", ",".join(gesture_names), "--seed", str(seed),
                   "--duration-s", str(duration_s), "--set", f"motion.data_dir={tmp / ('data-' + kb_arm)}",
                   "--set", f"sim.pause_s={PERSON_WAITS_S}", "--out", str(out), *extra]
            print(f"  {' '.join(cmd[2:])}", file=sys.stderr, flush=True)
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=duration_s + 180)
            if proc.returncode != 0:
                raise SystemExit(f"hubot demo --mode {mode} failed ({proc.returncode}):\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
            summary = json.loads((out / "summary.json").read_text())
            rows += [dict(r, mode=mode) for r in summary.get("fidelity", [])]
    print("Fidelity through the stack (sim truth: the robot's hand against the person's glove, Figs. 9-10)")
    print(f"{'mode':<12} {'gesture':<13} {'hand':<32} {'disp':>6} {'timing':>6} {'dir':>3} {'cm':>5}")
    for r in rows:
        print(f"{r['mode']:<12} {r['gesture'] or '?':<13} {r.get('hand', '?'):<32} {r['disparity']:>6.3f} "
              f"{r['timing_error']:>6.1%} {'yes' if r['direction_kept'] else 'NO':>3} {r.get('extent_cm') or 0:>5.1f}")
    summary = {}
    for label in dict.fromkeys(mode for mode, _, _ in STACK_RUNS):
        mine = [r for r in rows if r["mode"] == label]
        summary[label] = {"rows": len(mine),
                          "disparity_max": max((r["disparity"] for r in mine), default=None),
                          "timing_error_max": max((r["timing_error"] for r in mine), default=None),
                          "extent_cm_min": min((r["extent_cm"] for r in mine if r.get("extent_cm") is not None), default=None),
                          "direction_kept_all": all(r["direction_kept"] for r in mine),
                          "gestures_measured": sorted({(r["gesture"], r.get("hand", "?")) for r in mine if r["gesture"]})}
        print(f"{label}: worst disparity {summary[label]['disparity_max']}, worst timing error "
              f"{summary[label]['timing_error_max']}, smallest robot hand {summary[label]['extent_cm_min']} cm, "
              f"direction kept everywhere: {summary[label]['direction_kept_all']}, "
              f"{len(mine)} reproductions")
    return {"python": platform.python_version(), "rows": rows, "summary": summary}


def main(argv: list[str] | None = None) -> dict:
    """Every gesture x speed profile x arm, before and after; print the table, write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", nargs="*", help="gesture CSV files (columns x,y or t,x,y; see sim/gesture_library.py)")
    ap.add_argument("--quick", action="store_true", help="3 gestures, even speed only")
    ap.add_argument("--human-s", type=float, action="append", default=None, metavar="S",
                    help="also each gesture as a person's arm motion of S seconds (at rest at both ends, "
                         "minimum-jerk speed); repeatable; default 1.5 (none with --quick)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--stack", action="store_true",
                    help="through the real processes instead (hubot demo in imitation on each arm, then answers on "
                         "the other arm); library gestures only")
    ap.add_argument("--seed", type=int, default=0, help="--stack: the sim's seed")
    ap.add_argument("--gestures", default=",".join(GESTURE_NAMES), help="--stack: library gestures, comma-separated")
    ap.add_argument("--keep", type=Path, help="--stack: keep the demos' reports, recordings and knowledge bases in this new or empty folder")
    args = ap.parse_args(argv)
    if args.human_s is None:
        args.human_s = [] if args.quick else [1.5]
    if args.stack:
        names = [n for n in args.gestures.split(",") if n]
        unknown = sorted(set(names) - set(GESTURE_NAMES))
        if unknown or not names:
            ap.error(f"--gestures: {', '.join(unknown) or 'none given'} not in the library ({', '.join(GESTURE_NAMES)})")
        names = names[:3] if args.quick else names
        if args.keep:
            args.keep.mkdir(parents=True, exist_ok=True)
            if any(args.keep.iterdir()):  # an old knowledge base there would make every gesture known already
                ap.error(f"--keep: {args.keep} is not empty; give a new or empty folder")
        out = stack(names, 40.0 + (8.0 + PERSON_WAITS_S) * len(names), args.seed, args.keep)
        write_json(args.out.with_name("fidelity_stack.json") if args.out == RESULTS else args.out, out)
        return out
    rows = []
    # Speed profiles: the library's even phase speed, varied +-40 %, and a person's arm motion of
    # --human-s seconds (at rest at both ends, minimum-jerk speed profile).
    profiles = [("even", 0.0, None)] + ([] if args.quick else [("varied", 0.4, None)])
    profiles += [(f"human {h:g} s", 0.0, h) for h in args.human_s]
    for g, (name, path_xy) in enumerate(gestures(args.csv, args.quick)):
        for speed, warp, human in profiles:
            uv, t = demonstration(path_xy, warp, human)
            for arm in ("right", "left"):
                row = {"gesture": name, "speed": speed, "arm": arm}
                for stage in ("before", "after", "limited"):
                    t0 = time.process_time()
                    xyz, ts, m, scale, moved_cm = reproduce(uv, t, arm, stage, seed=g)
                    plan_s = time.process_time() - t0
                    fid = compare_paths(uv, t, xyz, ts, arm)
                    row[stage] = {"m": m, "extent_cm": extent_cm(xyz), "disparity": fid.disparity,
                                  "timing_error": fid.timing_error,
                                  "timing_error_mean": fid.timing_error_mean, "direction_kept": fid.direction_kept,
                                  "rotation_deg": fid.rotation_deg, "time_ms": plan_s * 1000.0, "scale": scale,
                                  "moved_cm": moved_cm}
                rows.append(row)
        print(f"  done {name}", file=sys.stderr, flush=True)
    print("Fidelity: glove path -> targets -> SSGA-2 -> played clip -> FK hand path, against the glove path")
    print(f"{'gesture':<13} {'speed':<11} {'arm':<5} | {'m':>2} {'disp':>6} {'timing':>6} {'dir':>3} | "
          f"{'m':>2} {'disp':>6} {'timing':>6} {'dir':>3} {'ms':>5} | {'disp':>6} {'timing':>6} {'dir':>3} {'size':>5} "
          f"{'cm':>5} {'moved':>5}")
    print(f"{'':<31} | {'before (m=10, untimed)':<22} | {'after (follows the gesture)':<28} | as played")
    for r in rows:
        b, a, lim = r["before"], r["after"], r["limited"]
        print(f"{r['gesture']:<13} {r['speed']:<11} {r['arm']:<5} | {b['m']:>2} {b['disparity']:>6.3f} "
              f"{b['timing_error']:>6.1%} {'yes' if b['direction_kept'] else 'NO':>3} | {a['m']:>2} "
              f"{a['disparity']:>6.3f} {a['timing_error']:>6.1%} {'yes' if a['direction_kept'] else 'NO':>3} "
              f"{a['time_ms']:>5.0f} | {lim['disparity']:>6.3f} {lim['timing_error']:>6.1%} "
              f"{'yes' if lim['direction_kept'] else 'NO':>3} {lim['scale']:>5.2f} {lim['extent_cm']:>5.1f} {lim['moved_cm']:>5.1f}")
    summary = {}
    for stage in ("before", "after", "limited"):
        got = [r[stage] for r in rows]
        summary[stage] = {"disparity_max": max(a["disparity"] for a in got),
                          "extent_cm_min": min(a["extent_cm"] for a in got),
                          "timing_error_max": max(a["timing_error"] for a in got),
                          "direction_kept_all": all(a["direction_kept"] for a in got)}
        print(f"{stage}: smallest hand extent {summary[stage]['extent_cm_min']:.1f} cm, "
              f"worst disparity {summary[stage]['disparity_max']:.3f}, worst timing error "
              f"{summary[stage]['timing_error_max']:.1%}, direction kept everywhere: "
              f"{summary[stage]['direction_kept_all']}")
    out = {"python": platform.python_version(), "playback_hz": PLAYBACK_HZ, "rows": rows, "summary": summary}
    write_json(args.out, out)
    return out


if __name__ == "__main__":
    main()
