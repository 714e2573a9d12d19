"""The demo's report: figures, tables, a video and ``summary.json`` from a recording and the knowledge base.

``build_report`` writes ``index.html`` (static, opens from disk), ``fig*.png``,
``session.mp4`` and ``summary.json`` into the report folder and returns the page's path.
"""
from __future__ import annotations

import json
import logging
import statistics
import time
from pathlib import Path
from typing import Any

from common.config import Config
from common.errors import HubotError
from hubot.report import figures, html, stages
from hubot.report.session import Episode, Session, load
from motion_cpu.planning.reach import plane_extent_m

log = logging.getLogger(__name__)

try:  # the imitation-fidelity measure lives with the evaluation tools
    from evaluation.fidelity import compare_paths
    FIDELITY_NOTE = ""
except ImportError as err:
    compare_paths = None
    FIDELITY_NOTE = f"no fidelity figure: evaluation.fidelity is not available ({err})"


def _r(x: float | None, nd: int = 3) -> float | None:
    return None if x is None else round(float(x), nd)


def _fidelity(s: Session, ep: Episode, image_size: tuple[int, int]) -> tuple[dict | None, str]:
    if compare_paths is None:
        return None, FIDELITY_NOTE
    uv, ut = figures.person_path(s, ep)
    arm, xyz, rt, hand = figures.compared_path(s, ep)
    if len(uv) < 3 or len(xyz) < 3:
        return None, "no fidelity figure: too few samples of the person's or the robot's hand"
    try:
        r = compare_paths(uv, ut, xyz, rt, arm, image_size=image_size)
    except (HubotError, ValueError, ArithmeticError) as err:  # paths it cannot compare (too short, still)
        return None, f"no fidelity figure for {ep.name}: {err}"
    return {"gesture": ep.name, "episode": ep.index + 1, "result": ep.result, "answer": ep.detail.get("answer"),
            "hand": hand, "disparity": _r(r.disparity), "timing_error": _r(r.timing_error),
            "direction_kept": bool(r.direction_kept),
            # How big the robot drew it (sim truth): the larger side of its hand path's box in the target plane.
            "extent_cm": _r(plane_extent_m(xyz) * 100.0, 1)}, ""


def _stage_figures(s: Session, cfg: Config, out: Path) -> tuple[list[dict[str, str]], str]:
    """Figs. 3 and 4 from the recorded frames replayed into a fresh sensing pipeline (``stages.py``), or a note."""
    target = stages.pick_frame(s)
    if target is None:
        return [], "no Figs. 3-4: the recording holds no camera frames"
    head = cfg.sensing.motion_model() == "head"
    frames = stages.session_frames(s, head, cfg.motion.head_pose_rate_hz)
    st = stages.replay(frames, cfg.sensing, cfg.ssga1, cfg.camera.hfov_deg, target)
    if st is None:
        return [], f"no Figs. 3-4: the recorded frames replayed show no person from frame {target} on"
    poses = " and the head poses recorded with them" if head else ""
    replayed = (f"replaying the recorded frames up to frame {st.frame}{poses} into a fresh sensing pipeline with "
                f"this run's config (the live process keeps no intermediate images)")
    levels = (f"{st.levels} levels per channel" if st.levels not in (0, 256)
              else "off in this run, sensing.colour_levels = 0, so B is A")
    return [{"id": "fig3", "file": figures.fig3(st, out / "fig3.png"),
             "caption": f"Fig. 3: human search on frame {st.frame}, as in the paper: (A) the camera frame, (B) its "
                        f"colours reduced ({levels}), beside it the long-term memory as the camera sees it now, in "
                        f"the same colours, (C) their difference (max over R, G, B), (D) after the threshold "
                        f"({st.threshold}) and the morphological filter, (E) the largest region, the person (green). "
                        f"Made by {replayed}"},
            {"id": "fig4", "file": figures.fig4(st, out / "fig4.png"),
             "caption": f"Fig. 4: the glove on the same frame (section 2.1; the paper's own Fig. 4 shows the spiking "
                        f"neurons): the crop around the hand, the glove mask (blue: the HSV thresholds; white: what "
                        f"SSGA-1 searched, glove colour that moves, on the glove's blob) and SSGA-1's population of "
                        f"square templates (yellow), the best one red with its ring dashed, the refined centre "
                        f"cyan. Same replay as Fig. 3"}], ""


def _trial_rows(s: Session) -> list[dict[str, Any]]:
    rows = []
    for e in s.episodes:
        d = e.detail
        end_s = lambda t: None if t is None else _r((t - e.t_ns) / 1e9, 2)  # noqa: E731
        rows.append({"episode": e.index + 1, "gesture": e.name, "result": e.result, "node": e.node,
                     "status": ("new" if d.get("new") else "known") if e.result == "trial" else
                     ("known" if e.result == "recognised" else None),
                     "fitness": d.get("fitness"), "mean_error_mm": d.get("mean_error_mm"),
                     "evaluations": d.get("evaluations"), "plan_ms": d.get("plan_ms"), "scale": d.get("scale"),
                     "ssga2_ms": d.get("ssga2_ms"),
                     # What the trial gave up to fit the arm at the person's tempo (docs/learning.md).
                     "size_cm": d.get("size_cm"), "lateness": d.get("lateness"), "gave_up": d.get("gave_up"),
                     "moved_cm": d.get("moved_cm"), "answer": d.get("answer"),
                     "duration_s": e.duration_s,
                     "to_result_s": end_s(e.result_t_ns), "to_played_s": end_s(e.played_t_ns)})
    return rows


def _recognition(s: Session, known_before: set[int]) -> list[dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for e in s.episodes:
        r = out.setdefault(e.name or "?", {"gesture": e.name or "?", "learned": [], "new": [], "known": [],
                                           "answered": [], "unknown": 0})
        if e.result == "trial":
            r["learned"].append(e.node)
            (r["new"] if e.detail.get("new") else r["known"]).append(e.node)
        elif e.result == "recognised" and e.played_t_ns is not None:
            r["answered"].append(e.node)
        elif e.result == "unknown_gesture":
            r["unknown"] += 1
    rows = []
    for r in out.values():
        nodes = set(r["learned"]) | set(r["answered"])
        join = lambda xs: " ".join(str(x) for x in sorted(set(xs))) or "-"  # noqa: E731
        rows.append({"gesture": r["gesture"], "learned_nodes": join(r["learned"]), "new_nodes": join(r["new"]),
                     "known_nodes": join(r["known"]), "answered_nodes": join(r["answered"]),
                     "known_from_earlier_run": "yes" if nodes & known_before else "no", "unknown": r["unknown"]})
    return sorted(rows, key=lambda r: r["gesture"])


def _median(xs: list[float]) -> float | None:
    xs = [x for x in xs if x is not None]
    return _r(statistics.median(xs), 2) if xs else None


def _kb_trials(cfg: Config, ids: set[int]) -> list[Any]:
    from hubot import kb as kbtool
    if not ids or not kbtool.kb_path(cfg).is_file():
        return []
    with kbtool.open_existing(cfg) as kb:
        return [t for t in kb.trials() if t.id in ids]


def build_report(mcap_path: str | Path, out_dir: str | Path, cfg: Config, *, known_before: set[int] | None = None,
                 mode: str = "?", reason: str = "?", gestures: list[str] | None = None) -> Path:
    """Write the report folder from a recording; returns ``index.html``'s path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    known_before = set(known_before or ())
    s = load(mcap_path, cfg.zenoh.prefix)
    image_size = (cfg.sim.camera_width, cfg.sim.camera_height)
    if mode == "?" and s.behaviours:  # a recording given alone: the mode its motion state reported
        mode = s.behaviours[0][1]
    if not gestures:
        gestures = sorted({e.name for e in s.episodes if e.name})
    notes, figs, fidelity = [], [], []
    for line in s.damage:  # a damaged chunk is skipped: say so once, on stderr and on the page
        log.warning("%s; the report is built from the rest", line)
        notes.append(f"{line}; this report is built from the rest of the recording")
    learned = [e for e in s.episodes if e.result in ("trial", "recognised") and e.played_t_ns is not None]
    if not s.episodes:
        notes.append("the robot cut no gesture from the hand stream in this session: nothing to show but the recording")
    figs.append({"id": "story", "file": figures.timeline(s, out / "story.png"),
                 "caption": "The story: the behaviour that ran over the session (search, interaction, imitation), "
                            "with each gesture the robot cut and what it did with it"})
    stage_figs, note = _stage_figures(s, cfg, out)
    figs.extend(stage_figs)
    if note:
        notes.append(note)
    if learned:
        first = next((e for e in learned if e.name and e.name.startswith("circle")), learned[0])
        figs.append({"id": "fig7", "file": figures.fig7(s, first, out / "fig7.png"),
                     "caption": f"Fig. 7: {first.name}: key head-camera frames with the detected hand (red) beside "
                                f"the robot reproducing it, rendered from the sim's joint truth"})
    figs.append({"id": "fig8", "file": figures.fig8(s, out / "fig8.png"),
                 "caption": "Fig. 8: the SOM node selected per trial"})
    shown: set[str] = set()
    for e in learned:
        if e.name in shown:
            continue
        shown.add(e.name)
        fid, note = _fidelity(s, e, image_size)
        if fid:
            fidelity.append(fid)
        elif note and note not in notes:
            notes.append(note)
        name = f"fig9_{len(shown)}_{(e.name or 'gesture').replace('/', '_')}.png"
        figs.append({"id": f"fig9_{len(shown)}", "file": figures.fig9_10(s, e, out / name, fid, note),
                     "caption": f"Figs. 9-10: {e.name}: the person's hand path beside the robot hand's path"})
    trial_events = s.trial_events()  # imitation's trials and interaction's background refinements
    names = {d.get("trial"): name for _, d, name in trial_events}
    trials = _kb_trials(cfg, {t for t in names if t is not None})
    figs.append({"id": "fig11", "file": figures.fig11(trials, names, out / "fig11.png"),
                 "caption": "Fig. 11: SSGA-2's best fitness over evaluations for each trial of this session "
                            "(imitation's and the background refinements of answered gestures)"})
    refined = sum(1 for _, d, _ in trial_events if d.get("source") == "refine")
    figs.append({"id": "fig_loop", "file": figures.fig_loop(trial_events, out / "fig_loop.png"),
                 "caption": f"The trial loop (Figs. 8 and 11 over repetitions): every trial on a SOM node, in "
                            f"order. Filled: imitation's trial; hollow: a known gesture answered in interaction "
                            f"and then refined in the background ({refined} in this session), SSGA-2 starting "
                            f"from the node's best trajectory (eq. 6). Left: the trial's size-free score and "
                            f"the node's stored best after it (the knowledge base keeps the better); right: the "
                            f"evaluations SSGA-2 used"})
    try:
        from hubot.report.video import write_video
        video = write_video(s, out / "session.mp4", cfg.demo, cfg.sim.camera_rate_hz)
    except (OSError, RuntimeError) as err:  # no ffmpeg: the report stands without the video
        log.warning("no video: %s", err)
        notes.append(f"no video: {err}")
        video = {"file": None, "frames": 0, "seconds": 0.0}
    rows = _trial_rows(s)
    timings = {"session_s": _r(s.duration_s, 1), "gestures": len(s.episodes),
               "trials": sum(1 for e in s.episodes if e.result == "trial"),
               "refinements": refined,
               "answers": sum(1 for e in s.episodes if e.result == "recognised" and e.played_t_ns is not None),
               "plan_ms_median": _median([r["plan_ms"] for r in rows]),
               "plan_ms_max": max([r["plan_ms"] for r in rows if r["plan_ms"] is not None], default=None),
               # Each SSGA-2 run of the trials (plan_ms is a whole trial: several runs, the timing, the commit).
               "ssga2_ms_median": _median([x for r in rows for x in (r["ssga2_ms"] or [])]),
               "gesture_end_to_result_s_median": _median([r["to_result_s"] for r in rows]),
               "gesture_end_to_played_s_median": _median([r["to_played_s"] for r in rows]),
               "sensing_fps_median": _median(s.sensing_fps), "sim_real_time_factor_median": _median(s.sim_rtf)}
    summary = {"title": "Hubot demo report", "generated": time.strftime("%Y-%m-%d %H:%M:%S"), "mode": mode,
               "reason": reason, "gestures": list(gestures or []), "known_before": sorted(known_before),
               "recording": {"file": Path(mcap_path).name, "messages": sum(s.counts.values()),
                             "duration_s": _r(s.duration_s, 1), "keys": dict(s.counts)},
               "behaviour_changes": [{"t_s": _r((t - s.t0_ns) / 1e9, 1), "behaviour": d.get("behaviour"),
                                      "reason": d.get("reason")} for t, k, d in s.events if k == "behaviour_changed"],
               "figures": figs, "video": video, "recognition": _recognition(s, known_before), "trials": rows,
               "timings": timings, "fidelity": fidelity, "notes": notes,
               "trial_loop": figures.loop_rows(trial_events)}
    (out / "summary.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    index = out / "index.html"
    index.write_text(html.page(summary), encoding="utf-8")
    return index
