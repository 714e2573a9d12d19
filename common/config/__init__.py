"""One validated config for every process: defaults -> TOML file -> environment -> command line.

A bad value raises :class:`common.errors.ConfigError` with one line naming the key,
the value and what is allowed. ``docs/config.md`` is the reference.
"""
from __future__ import annotations

import dataclasses
import inspect
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from common.config.behaviour import BehaviourConfig
from common.config.camera import CameraConfig
from common.config.cia402 import Cia402Config
from common.config.demo import DemoConfig
from common.config.learning import FsnnConfig, SegmentationConfig, SomConfig, Ssga2Config
from common.config.motion import MotionConfig
from common.config.search import SearchConfig
from common.config.network import CanConfig, ZenohConfig
from common.config.perception import SensingConfig, Ssga1Config
from common.config.sim import SimConfig
from common.config.supervise import SuperviseConfig
from common.config.view import ViewConfig
from common.errors import ConfigError

ENV_PREFIX = "HUBOT_"
ENV_CONFIG_FILE = "HUBOT_CONFIG"


@dataclass
class Config:
    """Every tunable of the system, one dataclass per TOML section."""

    zenoh: ZenohConfig = field(default_factory=ZenohConfig)
    can: CanConfig = field(default_factory=CanConfig)
    cia402: Cia402Config = field(default_factory=Cia402Config)
    camera: CameraConfig = field(default_factory=CameraConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    sensing: SensingConfig = field(default_factory=SensingConfig)
    ssga1: Ssga1Config = field(default_factory=Ssga1Config)
    motion: MotionConfig = field(default_factory=MotionConfig)
    search: SearchConfig = field(default_factory=SearchConfig)
    behaviour: BehaviourConfig = field(default_factory=BehaviourConfig)
    segmentation: SegmentationConfig = field(default_factory=SegmentationConfig)
    fsnn: FsnnConfig = field(default_factory=FsnnConfig)
    som: SomConfig = field(default_factory=SomConfig)
    ssga2: Ssga2Config = field(default_factory=Ssga2Config)
    supervise: SuperviseConfig = field(default_factory=SuperviseConfig)
    demo: DemoConfig = field(default_factory=DemoConfig)
    view: ViewConfig = field(default_factory=ViewConfig)


SECTIONS: dict[str, type] = {f.name: f.default_factory().__class__ for f in dataclasses.fields(Config)}  # type: ignore[misc]

#: Keys that moved to another section or name, (section, old key) -> "section.key" now (then maybe a
#: hint): an old config file is refused with a line naming the new key, not with a bare "unknown key".
MOVED_KEYS: dict[tuple[str, str], str] = {
    ("sensing", "camera_hfov_deg"): "camera.hfov_deg",
    ("search", "camera_hfov_deg"): "camera.hfov_deg",
    ("sim", "camera_fov_deg"): "camera.hfov_deg",
    ("sensing", "follow_view"): 'sensing.camera_motion ("fixed" for false; "head" or "image" for true)',
    ("sensing", "use_head_pose"): 'sensing.camera_motion ("head" uses the head\'s pose; "image" leaves it out)',
}

#: Keys that were removed, (section, old key) -> why and what to do instead: refused with that line.
REMOVED_KEYS: dict[tuple[str, str], str] = {
    ("can", "bitrate"): "the bus's bit rate is set where the interface comes up (BitRate= in "
                        "deploy/networkd/80-hubot-can0.network), never by a process; delete the key",
    **{("som", key): "the SOM learns online only, with no batch training and no neighbourhood (measured: a "
                     "neighbourhood orders nothing and merges classes; docs/learning.md, SOM); delete the key"
       for key in ("epochs", "learning_rate", "learning_rate_end", "radius", "radius_end")},
}


def parse_value(raw: str) -> Any:
    """Read an environment or command-line value as a TOML literal, else as a plain string."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


def _coerce(section: str, key: str, value: Any, default: Any) -> Any:
    """Let an int stand for a float (``rate = 100``); everything else is checked by the section."""
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def _merge(tree: dict[str, dict[str, Any]], updates: Mapping[str, Any], origin: str) -> None:
    """Merge ``{section: {key: value}}`` into ``tree``, rejecting unknown sections and keys."""
    for section, values in updates.items():
        if section not in SECTIONS:
            raise ConfigError(f"config {origin}: unknown section [{section}]; sections are: {', '.join(SECTIONS)}")
        if not isinstance(values, Mapping):
            raise ConfigError(f"config {origin}: [{section}] must be a table, got {values!r}")
        known = {f.name for f in dataclasses.fields(SECTIONS[section])}
        for key, value in values.items():
            if (section, key) in MOVED_KEYS:
                raise ConfigError(f"config {origin}: {section}.{key} moved to {MOVED_KEYS[section, key]}")
            if (section, key) in REMOVED_KEYS:
                raise ConfigError(f"config {origin}: {section}.{key} was removed: {REMOVED_KEYS[section, key]}")
            if key not in known:
                raise ConfigError(f"config {origin}: unknown key [{section}] {key}; keys are: {', '.join(sorted(known))}")
            tree.setdefault(section, {})[key] = value


def _split_dotted(item: str, origin: str) -> tuple[str, str, str]:
    """Split ``section.key=value`` into its three parts."""
    name, sep, raw = item.partition("=")
    section, dot, key = name.strip().partition(".")
    if not sep or not dot or not section or not key:
        raise ConfigError(f"config {origin}: {item!r} must look like section.key=value, e.g. can.interface=virtual")
    return section, key, raw.strip()


def load_config(path: str | os.PathLike | None = None, *, overrides: list[str] | None = None,
                environ: Mapping[str, str] | None = None) -> Config:
    """Build the config: defaults, then the TOML file, then ``HUBOT_SECTION__KEY`` variables, then ``overrides``.

    ``path`` defaults to ``$HUBOT_CONFIG`` when set; ``overrides`` are ``section.key=value`` strings.
    """
    environ = os.environ if environ is None else environ
    tree: dict[str, dict[str, Any]] = {}
    path = path if path is not None else environ.get(ENV_CONFIG_FILE) or None
    if path is not None:
        p = Path(path).expanduser()
        try:
            data = tomllib.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ConfigError(f"config file {p}: not found") from None
        except (OSError, UnicodeDecodeError) as err:
            raise ConfigError(f"config file {p}: cannot be read ({err})") from None
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"config file {p}: not valid TOML ({err})") from None
        _merge(tree, data, f"file {p}")
    for name, raw in sorted(environ.items()):
        if name.startswith(ENV_PREFIX) and "__" in name and name != ENV_CONFIG_FILE:
            section, _, key = name[len(ENV_PREFIX):].lower().partition("__")
            _merge(tree, {section: {key: parse_value(raw)}}, f"environment {name}")
    for item in overrides or []:
        section, key, raw = _split_dotted(item, "--set")
        _merge(tree, {section: {key: parse_value(raw)}}, f"--set {item}")
    sections = {}
    for section, cls in SECTIONS.items():
        defaults = cls()
        values = {k: _coerce(section, k, v, getattr(defaults, k)) for k, v in tree.get(section, {}).items()}
        try:
            sections[section] = cls(**values)
        except TypeError as err:  # pragma: no cover - guarded by _merge
            raise ConfigError(f"config [{section}]: {err}") from None
    return Config(**sections)


def field_comments(cls: type) -> dict[str, list[str]]:
    """The ``#:`` comment lines written above each field in a section's source."""
    out: dict[str, list[str]] = {}
    pending: list[str] = []
    for line in inspect.getsource(cls).splitlines():
        stripped = line.strip()
        if stripped.startswith("#:"):
            pending.append(stripped[2:].strip())
            continue
        m = re.match(r"(\w+)\s*:", stripped)
        if m and pending:
            out[m.group(1)] = pending
        pending = []
    return out


def to_toml(config: Config, *, comments: bool = False) -> str:
    """Render a config as TOML (the format ``load_config`` reads), optionally with each key's comment."""
    def lit(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(lit(x) for x in v) + "]"
        raise TypeError(f"cannot render {v!r} as TOML")
    out = []
    for section, cls in SECTIONS.items():
        if comments and cls.__doc__:
            out.append(f"# {cls.__doc__.strip().splitlines()[0]}")
        out.append(f"[{section}]")
        notes = field_comments(cls) if comments else {}
        for fld in dataclasses.fields(getattr(config, section)):
            out.extend(f"# {line}" for line in notes.get(fld.name, []))
            out.append(f"{fld.name} = {lit(getattr(getattr(config, section), fld.name))}")
        out.append("")
    return "\n".join(out)


__all__ = ["Config", "ConfigError", "load_config", "parse_value", "to_toml", "SECTIONS"]
