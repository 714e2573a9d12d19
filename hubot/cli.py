"""``hubot``: run the whole stack or the demo, switch modes, read status, record and replay, manage what was learned.

``hubot --help`` lists the commands.
"""
from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from common.cli import client
from common.cli.flags import add_common_flags, config_from, die, overrides_from
from common.config import to_toml
from common.errors import HubotError
from common.lifecycle import ShutdownSignal, setup_logging
from common.modes import MODE_WORDS


def _passthrough(args: argparse.Namespace) -> list[str]:
    """The config flags every child gets, so the whole stack sees one config."""
    out = ["--log-level", args.log_level]
    if args.config:
        out += ["--config", args.config]
    for item in overrides_from(args):
        out += ["--set", item]
    return out


def cmd_up(args: argparse.Namespace) -> int:
    from common.cli.supervisor import StartupError, Supervisor

    cfg = config_from(args)
    log_dir = Path(args.log_dir or Path(cfg.motion.data_dir).expanduser() / "logs")
    motion_args = (["--diagnostic", args.diagnostic] if args.diagnostic else []) + (["--mode", args.mode] if args.mode else [])
    sim_args = ["--no-camera"] if args.no_camera else []
    stop = ShutdownSignal()
    sup = Supervisor(cfg, _passthrough(args), log_dir, echo=args.verbose, with_sensing=not args.no_sensing,
                     motion_args=motion_args, sim_args=sim_args)
    code = 0
    stack = contextlib.ExitStack()
    try:
        sup.start(lambda line: print(f"hubot up: {line}", flush=True))
        if args.events:
            stack.enter_context(client.print_events(cfg, prefix="hubot up: event "))
        names = ", ".join(c.name for c in sup.children)
        print(f"hubot up: all up ({names}); Zenoh entry {cfg.zenoh.entry}; logs in {log_dir}; Ctrl-C stops", flush=True)
        dead = sup.watch(stop.event)
        if dead is not None:
            print(f"hubot up: {dead.describe_failure()}", file=sys.stderr, flush=True)
            code = 1
    except StartupError as err:
        print(f"hubot up: {err}", file=sys.stderr, flush=True)
        code = 1
    finally:
        stack.close()
        codes = sup.stop()
        print("hubot up: stopped " + ", ".join(f"{n} (exit {c})" for n, c in codes.items()), flush=True)
    return code


def cmd_mode(args: argparse.Namespace) -> int:
    cfg = config_from(args)
    if args.action == "set":
        if not args.word:
            die("hubot mode set needs a mode: search, interaction, imitation or auto")
        state = client.set_mode(cfg, args.word)
    else:
        state = client.get_state(cfg)
    print(f"mode={state.mode} behaviour={state.behaviour} estop={str(state.estop).lower()}")
    return 0


def cmd_estop(args: argparse.Namespace) -> int:
    state = client.estop(config_from(args), args.action)
    print(f"estop={str(state.estop).lower()}")
    return 0


def cmd_events(args: argparse.Namespace) -> int:
    stop = ShutdownSignal()
    with client.print_events(config_from(args)):
        stop.wait()
    return 0


def cmd_status(args: argparse.Namespace) -> int:
    st = client.status(config_from(args))
    for name, up in st["alive"].items():
        print(f"{name:8s} {'alive' if up else 'DOWN'}")
    m = st.get("motion")
    if m:
        print(f"motion   mode={m['mode']} behaviour={m['behaviour']} estop={str(m['estop']).lower()} "
              f"servos {m['servos_alive']}/{m['servos_total']} alive, "
              f"holding: {', '.join(n for n, j in m['joints'].items() if j['holding']) or 'none'}")
        drives = {n: j for n, j in m["joints"].items() if "drive_state" in j}
        if drives:  # can.protocol = cia402: each drive's CiA 402 state, grouped, and any EMCY
            by_state: dict[str, list[str]] = {}
            for n, j in drives.items():
                by_state.setdefault(j["drive_state"] or "not heard", []).append(n)
            print("drives   " + "; ".join(f"{state}: {', '.join(names) if len(names) < len(drives) else 'all'}"
                                          for state, names in by_state.items()))
            emcy = [f"{n} {j['last_emcy']}" for n, j in drives.items() if j.get("last_emcy") not in (None, "0x0000")]
            if emcy:
                print(f"drives   last EMCY: {', '.join(emcy)}")
    s = st.get("sim")
    if s:
        print(f"sim      t={s['sim_time_s']:.1f}s rtf={s['real_time_factor']:.2f} estop={str(s['estop']).lower()} "
              f"rejected_frames={s['rejected_frames']} camera_frames={s['camera_frames']}")
    se = st.get("sensing")
    if se:
        print(f"sensing  camera={se.get('camera')} motion={(se.get('detail') or {}).get('camera_motion')} "
              f"ok={se.get('camera_ok')} frames={se.get('frames')} fps={se.get('fps')}")
    return 0 if all(st["alive"].values()) else 1


def cmd_config(args: argparse.Namespace) -> int:
    cfg = config_from(args)
    if args.action == "show":
        print(to_toml(cfg, comments=args.comments), end="")
    else:
        print("config ok")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from hubot import demo
    return demo.run(args, _passthrough(args))


def cmd_record(args: argparse.Namespace) -> int:
    from hubot import record
    stop = ShutdownSignal()
    return record.run(config_from(args), args.file, stop.event, duration_s=args.duration_s)


def cmd_replay(args: argparse.Namespace) -> int:
    from hubot import replay
    if args.rate < 0:
        die(f"--rate {args.rate}: must be >= 0 (0 = as fast as possible)")
    from hubot.mcap_io import verify
    verify(args.file)
    stop = ShutdownSignal()
    keys = args.keys or list(replay.DEFAULT_KEYS)
    print(f"hubot replay: publishing {', '.join(keys)} of {args.file} at {args.rate or 'full'} x speed", flush=True)
    counts = replay.replay(config_from(args), args.file, rate=args.rate, keys=keys, stop=stop.event)
    print(f"hubot replay: published {sum(counts.values())} messages on {len(counts)} keys", flush=True)
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from hubot.view import server
    stop = ShutdownSignal()
    return server.run(config_from(args), stop.event, say=lambda line: print(line, flush=True))


def cmd_rrd(args: argparse.Namespace) -> int:
    from hubot.view.rerun_export import to_rrd
    out = to_rrd(args.file, args.out or Path(args.file).with_suffix(".rrd"))
    print(f"hubot rrd: {out} (open it with: rerun {out})")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from hubot.report import build_report
    index = build_report(args.file, args.out, config_from(args))
    print(f"hubot report: {index}")
    return 0


def cmd_kb(args: argparse.Namespace) -> int:
    from hubot import kb
    cfg = config_from(args)
    if args.action == "list":
        return kb.cmd_list(cfg)
    if args.action == "reset":
        return kb.cmd_reset(cfg, args.yes)
    if args.arg is None:
        die(f"hubot kb {args.action} needs {'a NODE number' if args.action == 'show' else 'a FILE'}")
    if args.action == "show":
        if not args.arg.isdigit():
            die(f"hubot kb show: {args.arg!r} is not a node number")
        return kb.cmd_show(cfg, int(args.arg))
    return (kb.cmd_export if args.action == "export" else kb.cmd_import)(cfg, args.arg)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hubot", description="Hubot imitation controller")
    sub = parser.add_subparsers(dest="command", required=True)
    up = sub.add_parser("up", help="start CAN bridge, motion, sim and sensing; Ctrl-C stops them all")
    add_common_flags(up)
    up.add_argument("--diagnostic", choices=["none", "wave"], help="run a diagnostic motion on the arms")
    up.add_argument("--mode", choices=MODE_WORDS, help="the motion process's start-up mode")
    up.add_argument("--events", action="store_true", help="print the motion process's events as they happen")
    up.add_argument("--no-camera", action="store_true", help="sim without camera rendering")
    up.add_argument("--no-sensing", action="store_true", help="do not start the sensing process")
    up.add_argument("--log-dir", help="where each process writes its log (default DATA_DIR/logs)")
    up.add_argument("-v", "--verbose", action="store_true", help="echo every process's output")
    up.set_defaults(func=cmd_up)
    mode = sub.add_parser("mode", help="set or get the motion mode")
    add_common_flags(mode, can=False)
    mode.add_argument("action", choices=["set", "get"])
    mode.add_argument("word", nargs="?", help="search, interaction, imitation or auto")
    mode.set_defaults(func=cmd_mode)
    es = sub.add_parser("estop", help="engage or release the latched e-stop")
    add_common_flags(es, can=False)
    es.add_argument("action", choices=["engage", "release"])
    es.set_defaults(func=cmd_estop)
    ev = sub.add_parser("events", help="print the motion process's events until Ctrl-C")
    add_common_flags(ev, can=False)
    ev.set_defaults(func=cmd_events)
    st = sub.add_parser("status", help="liveliness and health of every process")
    add_common_flags(st, can=False)
    st.set_defaults(func=cmd_status)
    cf = sub.add_parser("config", help="show the effective config, or check a config file")
    add_common_flags(cf)
    cf.add_argument("action", choices=["show", "check"])
    cf.add_argument("--comments", action="store_true", help="with show: each key's documentation as comments")
    cf.set_defaults(func=cmd_config)
    dm = sub.add_parser("demo", help="the whole story in the sim with a live view, ending with a report folder")
    add_common_flags(dm)
    from hubot.demo import add_arguments
    add_arguments(dm)
    dm.set_defaults(func=cmd_demo)
    rec = sub.add_parser("record", help="record every key of the key space into an MCAP file until Ctrl-C")
    add_common_flags(rec, can=False)
    rec.add_argument("file", help="the MCAP file to write, e.g. session.mcap")
    rec.add_argument("--duration-s", type=float, help="stop after this many seconds")
    rec.set_defaults(func=cmd_record)
    rp = sub.add_parser("replay", help="publish a recording back on Zenoh with its timing")
    add_common_flags(rp, can=False)
    rp.add_argument("file", help="an MCAP file written by hubot record or hubot demo")
    rp.add_argument("--rate", type=float, default=1.0, help="speed factor (2 = twice as fast, 0 = as fast as possible)")
    rp.add_argument("--keys", nargs="+", metavar="KEYEXPR",
                    help="keys to publish, relative to the prefix (default sim/**: camera and truth)")
    rp.set_defaults(func=cmd_replay)
    vw = sub.add_parser("view", help="serve the running stack live to Foxglove (WebSocket on view.host:view.port)")
    add_common_flags(vw, can=False)
    vw.set_defaults(func=cmd_view)
    rd = sub.add_parser("rrd", help="convert a recording for Rerun, joint states as plottable series")
    rd.add_argument("file", help="an MCAP recording")
    rd.add_argument("--out", help="the .rrd file to write (default: the recording's name with .rrd)")
    rd.set_defaults(func=cmd_rrd)
    rr = sub.add_parser("report", help="build the demo report folder from a recording")
    add_common_flags(rr, can=False)
    rr.add_argument("file", help="an MCAP recording")
    rr.add_argument("--out", required=True, help="the report folder to write")
    rr.set_defaults(func=cmd_report)
    kbp = sub.add_parser("kb", help="list, show, export, import or reset the knowledge base (motion.data_dir)")
    add_common_flags(kbp, can=False)
    kbp.add_argument("action", choices=["list", "show", "export", "import", "reset"])
    kbp.add_argument("arg", nargs="?", metavar="NODE|FILE", help="show: a node number; export/import: a JSON file")
    kbp.add_argument("--yes", action="store_true", help="reset without asking")
    kbp.set_defaults(func=cmd_kb)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging("WARNING" if args.command not in ("up",) else args.log_level)
    try:
        return args.func(args)
    except HubotError as err:
        die(err)


if __name__ == "__main__":
    sys.exit(main())
