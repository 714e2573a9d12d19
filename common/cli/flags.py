"""Flags every process and tool spells the same way, and turning them into a Config."""
from __future__ import annotations

import argparse
import sys
from typing import NoReturn

from common.config import Config, load_config
from common.errors import HubotError


def add_common_flags(parser: argparse.ArgumentParser, *, can: bool = True) -> None:
    """--config, --set, --connect, --prefix, --log-level (and --can-interface/--can-channel)."""
    g = parser.add_argument_group("common")
    g.add_argument("--config", metavar="FILE", help="TOML config file (default: $HUBOT_CONFIG, else built-in defaults)")
    g.add_argument("--set", metavar="SECTION.KEY=VALUE", action="append", default=[],
                   help="override one config value, e.g. --set can.watchdog_timeout_ms=80 (repeatable)")
    g.add_argument("--connect", metavar="ENDPOINT", help="Zenoh entry endpoint (zenoh.entry), e.g. tcp/127.0.0.1:7447")
    g.add_argument("--prefix", help="Zenoh key prefix (zenoh.prefix), default hubot")
    g.add_argument("--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    if can:
        g.add_argument("--can-interface", choices=["socketcan", "remote", "virtual"], help="python-can backend (can.interface)")
        g.add_argument("--can-channel", help="CAN channel (can.channel): vcan0, can0, ws://127.0.0.1:54701/, ...")


def overrides_from(args: argparse.Namespace) -> list[str]:
    """The ``section.key=value`` overrides the named flags stand for, then the raw --set ones."""
    out = []
    for flag, key in (("connect", "zenoh.entry"), ("prefix", "zenoh.prefix"),
                      ("can_interface", "can.interface"), ("can_channel", "can.channel")):
        value = getattr(args, flag, None)
        if value is not None:
            out.append(f'{key}="{value}"')
    return out + list(args.set)


def config_from(args: argparse.Namespace, extra: list[str] | None = None) -> Config:
    """Load the layered config for parsed flags; ``extra`` overrides come last."""
    return load_config(args.config, overrides=overrides_from(args) + list(extra or []))


def die(err: HubotError | str, code: int = 2) -> NoReturn:
    """Print one clear line and exit (no traceback for errors we raised on purpose)."""
    print(f"error: {err}", file=sys.stderr)
    sys.exit(code)
