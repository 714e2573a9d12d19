"""``hubot``: run the whole stack, switch modes, read status. ``hubot --help`` lists the commands."""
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
    s = st.get("sim")
    if s:
        print(f"sim      t={s['sim_time_s']:.1f}s rtf={s['real_time_factor']:.2f} estop={str(s['estop']).lower()} "
              f"rejected_frames={s['rejected_frames']} camera_frames={s['camera_frames']}")
    se = st.get("sensing")
    if se:
        print(f"sensing  camera={se.get('camera')} ok={se.get('camera_ok')} frames={se.get('frames')} fps={se.get('fps')}")
    return 0 if all(st["alive"].values()) else 1


def cmd_config(args: argparse.Namespace) -> int:
    cfg = config_from(args)
    if args.action == "show":
        print(to_toml(cfg, comments=args.comments), end="")
    else:
        print("config ok")
    return 0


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
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging("WARNING" if args.command != "up" else args.log_level)
    try:
        return args.func(args)
    except HubotError as err:
        die(err)


if __name__ == "__main__":
    sys.exit(main())
