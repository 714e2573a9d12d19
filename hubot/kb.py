"""``hubot kb list | show NODE | export FILE | import FILE | reset``: what the robot has learned.

Works on ``<motion.data_dir>/<som.knowledge_file>``. The export format (docs/demo.md,
"Knowledge base export") is one JSON object: ``format``, ``version``, the learned maps
(``arrays``), each node's best trajectory (``nodes``) and the trial history (``trials``).
``import`` reads at most ``som.knowledge_import_max_mb`` and refuses any key it does not know;
``import`` and ``reset`` take the data directory's lock first, so they refuse while the motion
process (which holds it for its lifetime) runs.
"""
from __future__ import annotations

import json
import math
import os
import stat
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from common.config import Config
from common.config.learning import SomConfig
from common.errors import HubotError, KnowledgeBaseError
from common.joints import ARM_JOINTS
from motion_cpu.learning.knowledge_base import DataDirBusy, DataDirLock, KnowledgeBase

FORMAT = "hubot-knowledge"
VERSION = 1
#: The learned maps the motion process stores beside the nodes (motion_cpu/learning/learner.py).
#: ``encoding_version`` says which encoding the maps were learned with (motion_cpu/learning/learner.py).
ARRAY_NAMES = ("som_weights", "som_hits", "fsnn_weights", "encoding_version")
#: Every key an export may hold, per level; import refuses any other (a file is not a carrier for
#: data this tool would silently drop or keep).
KEYS = {"": ("format", "version", "exported_s", "arrays", "nodes", "trials"),
        "arrays": ("shape", "data"),
        "nodes": ("node", "arm", "fitness", "updated_s", "trajectory_rad", "times_s", "score"),
        "trials": ("id", "time_s", "node", "new", "arm", "fitness", "fitness_history")}
#: How to stop the process that holds the data directory (its systemd unit in deploy/, or `hubot up`).
STOP_MOTION = "stop it first (`systemctl stop hubot-motion`, or Ctrl-C on `hubot up`)"


def kb_path(cfg: Config) -> Path:
    return Path(cfg.motion.data_dir).expanduser() / cfg.som.knowledge_file


def open_existing(cfg: Config) -> KnowledgeBase:
    """The knowledge base of ``cfg``; KnowledgeBaseError if there is none yet (reading never creates one)."""
    path = kb_path(cfg)
    if not path.is_file():
        raise KnowledgeBaseError(f"no knowledge base at {path} (nothing learned yet, or another motion.data_dir)")
    return KnowledgeBase(path.parent, path.name)


def _node_ids(kb: KnowledgeBase) -> list[int]:
    """Every node that has a stored trajectory (node ids range over the SOM's nodes)."""
    weights = kb.array("som_weights")
    seen = {t.node for t in kb.trials()}
    n = max([0 if weights is None else len(weights)] + [s + 1 for s in seen])
    return [i for i in range(n) if kb.node(i) is not None]


def snapshot(kb: KnowledgeBase) -> dict[str, Any]:
    """The whole knowledge base as the export object."""
    arrays = {}
    for name in ARRAY_NAMES:
        a = kb.array(name)
        if a is not None:
            arrays[name] = {"shape": list(a.shape), "data": a.ravel().tolist()}
    nodes = []
    for i in _node_ids(kb):
        m = kb.node(i)
        times = getattr(m, "times_s", None)
        nodes.append({"node": m.node, "arm": m.arm, "fitness": m.fitness, "updated_s": m.updated_s,
                      "trajectory_rad": np.asarray(m.trajectory_rad).tolist(),
                      "times_s": None if times is None else np.asarray(times, dtype=float).tolist(),
                      "score": m.score})
    trials = [{"id": t.id, "time_s": t.time_s, "node": t.node, "new": t.is_new, "arm": t.arm, "fitness": t.fitness,
               "fitness_history": np.asarray(t.fitness_history).tolist()} for t in kb.trials()]
    return {"format": FORMAT, "version": VERSION, "exported_s": time.time(), "arrays": arrays, "nodes": nodes,
            "trials": trials}


def _need(cond: bool, where: str, what: str) -> None:
    if not cond:
        raise KnowledgeBaseError(f"{where}: {what}")


def _matrix(value: Any, cols: int | None, where: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise KnowledgeBaseError(f"{where}: must be a list of rows of numbers") from None
    _need(a.ndim == 2 and (cols is None or a.shape[1] == cols) and len(a) > 0, where,
          f"must be a non-empty list of rows{'' if cols is None else f' of {cols} numbers'}, got shape {a.shape}")
    _need(bool(np.all(np.isfinite(a))), where, "holds a number that is not finite")
    return a


def _short(key: Any) -> str:
    """A key for a one-line message: repr'd, at most 60 characters."""
    text = repr(key)
    return text if len(text) <= 60 else text[:57] + "..."


def _known_keys(obj: dict, level: str, where: str) -> None:
    for key in obj:
        _need(key in KEYS[level], where, f"unknown key {_short(key)} (known: {', '.join(KEYS[level])})")


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def validate(doc: Any, source: str) -> dict[str, Any]:
    """Check an export object; raise KnowledgeBaseError saying the first thing that is wrong."""
    _need(isinstance(doc, dict) and doc.get("format") == FORMAT, source,
          f"not a Hubot knowledge export (expected \"format\": \"{FORMAT}\")")
    _need(doc.get("version") == VERSION, source,
          f"knowledge export version {doc.get('version')!r}; this hubot reads version {VERSION} only")
    _known_keys(doc, "", source)
    for key in ("arrays", "nodes", "trials"):
        _need(key in doc, source, f"missing {key!r}")
    _need(isinstance(doc["arrays"], dict), source, "'arrays' must be an object")
    for name, arr in doc["arrays"].items():
        _need(name in ARRAY_NAMES, source, f"unknown array {_short(name)} (known: {', '.join(ARRAY_NAMES)})")
        _need(isinstance(arr, dict), source, f"array {name!r} must be {{\"shape\": [...], \"data\": [...]}}")
        _known_keys(arr, "arrays", f"{source}: arrays[{name!r}]")
        try:
            a = np.asarray(arr["data"], dtype=float)
            _need(a.size == math.prod(arr["shape"]), source, f"array {name!r}: data does not fill its shape")
        except (TypeError, ValueError, KeyError):
            raise KnowledgeBaseError(f"{source}: array {name!r} must be {{\"shape\": [...], \"data\": [...]}}") from None
    _need(isinstance(doc["nodes"], list) and isinstance(doc["trials"], list), source, "'nodes' and 'trials' must be lists")
    for k, n in enumerate(doc["nodes"]):
        where = f"{source}: nodes[{k}]"
        _need(isinstance(n, dict) and isinstance(n.get("node"), int) and n["node"] >= 0, where, "needs an integer 'node' >= 0")
        _known_keys(n, "nodes", where)
        _need(n.get("arm") in ("right", "left"), where, "'arm' must be right or left")
        _need(_finite(n.get("fitness")), where, "needs a finite number 'fitness'")
        _need(n.get("score") is None or _finite(n["score"]), where, "'score' must be a finite number or null")
        traj = _matrix(n.get("trajectory_rad"), 4, f"{where}.trajectory_rad")
        if n.get("times_s") is not None:
            times = _matrix([n["times_s"]], len(traj), f"{where}.times_s")[0]
            _need(bool(np.all(np.diff(times) > 0)), f"{where}.times_s", "must be strictly increasing")
    for k, t in enumerate(doc["trials"]):
        where = f"{source}: trials[{k}]"
        _need(isinstance(t, dict) and isinstance(t.get("node"), int), where, "needs an integer 'node'")
        _known_keys(t, "trials", where)
        _need(isinstance(t.get("new"), bool) and t.get("arm") in ("right", "left"), where, "needs 'new' (bool) and 'arm'")
        _need(isinstance(t.get("fitness"), (int, float)) and isinstance(t.get("time_s"), (int, float)), where,
              "needs numbers 'fitness' and 'time_s'")
        _matrix(t.get("fitness_history"), 2, f"{where}.fitness_history")
    return doc


def read_bounded(p: Path, max_bytes: int, setting: str) -> bytes:
    """A file's bytes, refused when more than ``max_bytes``: by its size before reading, and while
    reading, since a device or a pipe has no size (at most ``max_bytes + 1`` bytes are read)."""
    limit = f"more than {setting} = {max_bytes / 1e6:g} MB allows (raise it if this export is genuine)"
    try:
        with open(p, "rb") as fh:
            st = os.fstat(fh.fileno())
            if stat.S_ISREG(st.st_mode) and st.st_size > max_bytes:
                raise KnowledgeBaseError(f"{p}: {st.st_size / 1e6:.1f} MB, {limit}")
            data = fh.read(max_bytes + 1)
    except OSError as err:
        raise KnowledgeBaseError(f"{p}: cannot be read ({err.strerror})") from None
    if len(data) > max_bytes:
        raise KnowledgeBaseError(f"{p}: {limit}")
    return data


def load_export(path: str | Path, max_bytes: int = int(SomConfig().knowledge_import_max_mb * 1e6)) -> dict[str, Any]:
    """Read and validate an export of at most ``max_bytes``; KnowledgeBaseError says what is wrong."""
    p = Path(path).expanduser()
    data = read_bounded(p, max_bytes, "som.knowledge_import_max_mb")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise KnowledgeBaseError(f"{p}: not a Hubot knowledge export (not UTF-8 text)") from None
    try:
        doc = json.loads(text)
    except ValueError as err:
        raise KnowledgeBaseError(f"{p}: not a Hubot knowledge export (not JSON: {err})") from None
    return validate(doc, str(p))


def import_into(kb: KnowledgeBase, doc: dict[str, Any]) -> None:
    """Write a validated export into an empty knowledge base in one transaction."""
    with kb.transaction():
        for name, arr in doc["arrays"].items():
            kb.put_array(name, np.asarray(arr["data"], dtype=float).reshape(arr["shape"]))
        for n in doc["nodes"]:
            extra = {} if n.get("times_s") is None else {"times_s": np.asarray(n["times_s"], dtype=float)}
            kb.put_node(n["node"], n["arm"], np.asarray(n["trajectory_rad"], dtype=float), n["fitness"],
                        updated_s=n.get("updated_s"), score=n.get("score"), **extra)
        for t in doc["trials"]:
            kb.add_trial(t["node"], t["new"], t["arm"], t["fitness"], np.asarray(t["fitness_history"], dtype=float),
                         time_s=t["time_s"])


def _files(cfg: Config) -> list[Path]:
    p = kb_path(cfg)
    return [q for q in (p, p.with_name(p.name + "-wal"), p.with_name(p.name + "-shm")) if q.exists()]


def cmd_list(cfg: Config, out: Callable[[str], None] = print) -> int:
    with open_existing(cfg) as kb:
        trials = kb.trials()
        out(f"{kb.path}: {len(trials)} trials")
        out(f"{'node':>4}  {'arm':5}  {'fitness':>9}  {'trials':>6}  {'configs':>7}  updated")
        for i in _node_ids(kb):
            m = kb.node(i)
            count = sum(1 for t in trials if t.node == i)
            out(f"{i:>4}  {m.arm:5}  {m.fitness:9.4f}  {count:>6}  {len(m.trajectory_rad):>7}  "
                f"{time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(m.updated_s))}")
    return 0


def cmd_show(cfg: Config, node: int, out: Callable[[str], None] = print) -> int:
    with open_existing(cfg) as kb:
        m = kb.node(node)
        if m is None:
            raise KnowledgeBaseError(f"node {node} has no learned motion in {kb.path} (see hubot kb list)")
        trials = [t for t in kb.trials() if t.node == node]
        out(f"node {node}: arm {m.arm}, best fitness {m.fitness:.5f}, {len(trials)} trials, "
            f"{len(m.trajectory_rad)} configurations (rad: {', '.join(ARM_JOINTS.get(m.arm, ()))})")
        for k, row in enumerate(np.asarray(m.trajectory_rad)):
            out(f"  {k:>2}: " + "  ".join(f"{v:+.4f}" for v in row))
        for t in trials:
            out(f"  trial {t.id}: {'new' if t.is_new else 'known'} fitness {t.fitness:.5f} "
                f"after {int(t.fitness_history[-1, 0]) if len(t.fitness_history) else 0} evaluations")
    return 0


def cmd_export(cfg: Config, path: str, out: Callable[[str], None] = print) -> int:
    with open_existing(cfg) as kb:
        doc = snapshot(kb)
    p = Path(path).expanduser()
    try:
        p.write_text(json.dumps(doc, indent=1), encoding="utf-8")
    except OSError as err:
        raise HubotError(f"{p}: cannot be written ({err.strerror})") from None
    out(f"exported {len(doc['nodes'])} nodes and {len(doc['trials'])} trials to {p}")
    return 0


def _exclusive(cfg: Config, what: str) -> DataDirLock:
    """The data directory's lock for ``hubot kb WHAT``; refused, saying how, while motion holds it."""
    try:
        return DataDirLock(kb_path(cfg).parent).acquire()
    except DataDirBusy as err:
        raise KnowledgeBaseError(f"hubot kb {what}: the knowledge base {kb_path(cfg)} is in use by the motion "
                                 f"process{', ' + err.holder if err.holder else ''}; {STOP_MOTION}, then run this "
                                 "again") from None


def cmd_import(cfg: Config, path: str, out: Callable[[str], None] = print) -> int:
    doc = load_export(path, int(cfg.som.knowledge_import_max_mb * 1e6))
    target = kb_path(cfg)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise KnowledgeBaseError(f"{target.parent}: cannot be created ({err.strerror})") from None
    with _exclusive(cfg, "import"), KnowledgeBase(target.parent, target.name) as kb:
        if kb.trials() or _node_ids(kb):
            raise KnowledgeBaseError(f"{kb.path} already holds learned knowledge; run `hubot kb reset` first")
        import_into(kb, doc)
    out(f"imported {len(doc['nodes'])} nodes and {len(doc['trials'])} trials into {target}")
    return 0


def cmd_reset(cfg: Config, yes: bool, out: Callable[[str], None] = print,
              ask: Callable[[str], str] | None = None) -> int:
    files = _files(cfg)
    if not files:
        out(f"nothing to reset: no knowledge base at {kb_path(cfg)}")
        return 0
    with _exclusive(cfg, "reset"):  # refused before asking while motion runs; held until the files are gone
        if not yes:
            if ask is None and not sys.stdin.isatty():
                raise HubotError("hubot kb reset deletes what the robot learned: confirm with --yes")
            ask = ask or input
            if ask(f"Delete everything learned in {kb_path(cfg)}? [y/N] ").strip().lower() not in ("y", "yes"):
                out("kept the knowledge base")
                return 1
        for f in _files(cfg):
            f.unlink()
    out(f"deleted {kb_path(cfg)}")
    return 0
