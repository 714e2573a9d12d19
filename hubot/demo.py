"""``hubot demo``: the whole story in the sim, a live view, and a report folder at the end.

Starts the stack (as ``hubot up`` does), records the session to MCAP, watches the events
until every chosen gesture has been learned (and, under ``auto``, a known one answered) or
the time is up, stops the stack and builds the report from the recording and the
knowledge base. A second run on the same data directory recognises what the first learned.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import sys
import threading
import time
from pathlib import Path

from common.cli.flags import config_from
from common.cli.supervisor import StartupError, Supervisor
from common.config import Config
from common.errors import HubotError
from common.lifecycle import ShutdownSignal
from hubot import kb as kbtool
from hubot.live_view import LiveView
from hubot.observer import Observer, View
from hubot.record import Recorder



def gesture_overrides(spec: str | None) -> list[str]:
    """``circle_cw,wave,my.csv`` -> sim.gestures / sim.gesture_csv overrides (CSV files by their suffix)."""
    if not spec:
        return []
    items = [s.strip() for s in spec.split(",") if s.strip()]
    if not items:
        raise HubotError("--gestures needs at least one name or CSV file, e.g. --gestures circle_cw,wave")
    lib = [s for s in items if not s.lower().endswith(".csv")]
    csv = [str(Path(s).expanduser().resolve()) for s in items if s.lower().endswith(".csv")]
    for c in csv:
        if not Path(c).is_file():
            raise HubotError(f"--gestures: no such CSV file {c}")
    return [f"sim.gestures={json.dumps(lib)}", f"sim.gesture_csv={json.dumps(csv)}"]


def seed_overrides(seed: int | None) -> list[str]:
    """The one --seed into every config section that has a ``seed``."""
    if seed is None:
        return []
    if seed < 0:
        raise HubotError(f"--seed {seed}: must be >= 0")
    out = []
    for f in dataclasses.fields(Config):
        section = f.default_factory()  # type: ignore[misc]
        if any(g.name == "seed" for g in dataclasses.fields(section)):
            out.append(f"{f.name}.seed={seed}")
    return out


def gesture_names(cfg: Config) -> list[str]:
    return list(cfg.sim.gestures) + [Path(c).stem for c in cfg.sim.gesture_csv]


def story_complete(v: View, names: list[str], mode: str) -> bool:
    """Every gesture learned and played (or answered); under ``auto`` also at least one answer on the arms."""
    done = set(v.reproduced) | set(v.answered)
    if mode == "interaction":
        return set(names) <= done
    if not set(names) <= done:
        return False
    return mode != "auto" or sum(len(a) for a in v.answered.values()) >= 1


def _known_nodes(cfg: Config) -> set[int]:
    """Nodes the knowledge base already holds before this run (what an earlier run learned)."""
    if not kbtool.kb_path(cfg).is_file():
        return set()
    with kbtool.open_existing(cfg) as kb:
        return {n["node"] for n in kbtool.snapshot(kb)["nodes"]}


def run(args: argparse.Namespace, passthrough: list[str]) -> int:
    """Run the demo; returns the exit code. ``passthrough`` are the config flags for the children."""
    extra = gesture_overrides(args.gestures) + seed_overrides(args.seed)
    demo_cfg = config_from(args, extra).demo  # [demo] may come from the file or --set
    if args.quick and not args.gestures:
        extra += [f"sim.gestures={json.dumps(demo_cfg.quick_gestures)}", "sim.gesture_csv=[]"]
    if args.mode == "auto":  # the walk-in is the search's part of the story; pinned modes start with the person there
        extra.append(f"sim.person_enter_s={demo_cfg.person_enter_s}")
    cfg = config_from(args, extra)
    limit_s = args.duration_s or (cfg.demo.quick_duration_s if args.quick else cfg.demo.duration_s)
    names = gesture_names(cfg)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out_dir = Path(args.out or Path(cfg.motion.data_dir).expanduser() / "reports" / stamp).expanduser().resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    mcap_path = out_dir / "session.mcap"
    log_dir = Path(args.log_dir or out_dir / "logs")
    known = _known_nodes(cfg)
    child_flags = passthrough + [x for o in extra for x in ("--set", o)]
    stop = ShutdownSignal()
    t_start = time.monotonic()
    deadline = t_start + max(10.0, limit_s - cfg.demo.report_reserve_s)
    sup = Supervisor(cfg, child_flags, log_dir, echo=False, motion_args=["--mode", args.mode])
    plain = LiveView(lambda: View(), force_plain=True)
    plain.say(f"mode {args.mode}, gestures {', '.join(names)}, at most {limit_s:.0f} s; "
              f"knowledge base {kbtool.kb_path(cfg)} ({len(known)} nodes known); logs in {log_dir}")
    code, reason = 0, "time limit reached"
    with contextlib.ExitStack() as stack:
        stack.callback(lambda: plain.say("stopped " + ", ".join(f"{n} (exit {c})" for n, c in sup.stop().items())))
        viewer = None
        if args.view:  # the live viewer is fed by the recorder's own translation: one PNG encode per frame
            from hubot.view.server import ViewServer, open_hint
            viewer = stack.enter_context(ViewServer(cfg.view))
            plain.say(f"live view: {open_hint(viewer)}")
        # Recording starts first (the session connects once motion listens), so the search is in it too.
        recorder = stack.enter_context(Recorder(cfg, mcap_path, on_view=viewer.publish if viewer else None))
        live = LiveView(lambda: observer.snapshot(), title=f"hubot demo ({args.mode})", force_plain=args.plain)
        observer = Observer(cfg, on_line=live.line, known_nodes=known, session=recorder.session)
        stack.callback(observer.close)
        try:
            sup.start(lambda line: plain.say(line))
        except StartupError as err:
            print(f"hubot demo: {err}", file=sys.stderr, flush=True)
            return 1
        watching = threading.Event()
        failed: list = []
        watcher = threading.Thread(target=lambda: failed.append(sup.watch(watching)), name="demo-watch", daemon=True)
        watcher.start()

        def stop_watching() -> None:
            watching.set()
            watcher.join(timeout=5.0)
        stack.callback(stop_watching)
        done_at = None
        with live:
            live.say(f"all up; recording to {mcap_path}")
            while not stop.wait(0.25):
                live.tick()
                dead = failed[0] if failed else None  # the supervisor restarts what it can; this one it could not
                if dead is not None:
                    print(f"hubot demo: {dead.describe_failure()}", file=sys.stderr, flush=True)
                    code, reason = 1, f"{dead.name} died"
                    break
                v = observer.snapshot()
                if done_at is None and story_complete(v, names, args.mode):
                    done_at = time.monotonic()
                if done_at is not None and time.monotonic() - done_at > cfg.demo.settle_s:
                    reason = "story complete"
                    break
                if time.monotonic() > deadline:
                    break
            else:
                reason = "interrupted"
            final = observer.snapshot()
            live.say(f"ending: {reason} after {time.monotonic() - t_start:.0f} s; {recorder.total} messages recorded")
    from hubot.report import build_report  # matplotlib and PyBullet load only now
    plain.say("building the report ...")
    index = build_report(mcap_path, out_dir, cfg, known_before=known, mode=args.mode, reason=reason,
                         gestures=names)
    if args.no_record:
        mcap_path.unlink(missing_ok=True)
    learned = ", ".join(f"{g} -> node {'/'.join(map(str, n))}" for g, n in final.learned.items()) or "nothing"
    plain.say(f"learned: {learned}")
    print(f"hubot demo: report: {index}", flush=True)
    return code


def add_arguments(p: argparse.ArgumentParser) -> None:
    from common.modes import MODE_WORDS
    p.add_argument("--mode", choices=MODE_WORDS, default="auto", help="the motion mode to run the story in (default auto)")
    p.add_argument("--quick", action="store_true",
                   help="a short story: demo.quick_gestures, at most demo.quick_duration_s (default 90 s)")
    p.add_argument("--gestures", metavar="LIST", help="comma-separated library gesture names and/or CSV files")
    p.add_argument("--seed", type=int, help="seed of everything random (sim person, trackers, policies)")
    p.add_argument("--duration-s", type=float, help="time limit in s (default demo.duration_s, 300; --quick 90)")
    p.add_argument("--out", metavar="DIR", help="report folder (default DATA_DIR/reports/<date-time>)")
    p.add_argument("--no-record", action="store_true", help="delete the session recording after the report is built")
    p.add_argument("--plain", action="store_true", help="plain lines even on a terminal")
    p.add_argument("--view", action="store_true",
                   help="serve the session live to Foxglove on view.host:view.port (docs/view.md)")
    p.add_argument("--log-dir", help="process logs (default REPORT/logs)")
