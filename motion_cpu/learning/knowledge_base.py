"""The knowledge base: SOM and FSNN weights, each node's best trajectory, and the trial history.

One SQLite file in the motion data directory, in WAL mode with synchronous=FULL, one
transaction per trial: a ``kill -9`` at any moment loses at most the trial in progress.
A file that is not a database, or was written by a newer schema, raises
:class:`KnowledgeBaseError`; it is never silently replaced. A schema-1 file (trajectories
without times) is migrated in place, in one transaction, on opening.
"""
from __future__ import annotations

import json
import sqlite3
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from common.errors import KnowledgeBaseError

SCHEMA_VERSION = 2  # 2: nodes.times_s (the timed configurations of a trajectory)
APPLICATION_ID = 0x48554254  # "HUBT", in the SQLite header, so other SQLite files are told apart

_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE arrays (name TEXT PRIMARY KEY, shape TEXT NOT NULL, data TEXT NOT NULL);
CREATE TABLE nodes (node INTEGER PRIMARY KEY, arm TEXT NOT NULL, trajectory_rad TEXT NOT NULL,
                    fitness REAL NOT NULL, updated_s REAL NOT NULL, times_s TEXT);
CREATE TABLE trials (id INTEGER PRIMARY KEY AUTOINCREMENT, time_s REAL NOT NULL, node INTEGER NOT NULL,
                     is_new INTEGER NOT NULL, arm TEXT NOT NULL, fitness REAL NOT NULL,
                     fitness_history TEXT NOT NULL);
"""


@dataclass(frozen=True)
class NodeMotion:
    """A SOM node's best trajectory so far."""

    node: int
    arm: str
    trajectory_rad: np.ndarray  # (m, 4)
    fitness: float
    updated_s: float  # wall-clock time (s since the epoch)
    #: (m,) seconds from the gesture's start at which each configuration is reached (None: untimed,
    #: a schema-1 trajectory; the player spreads it evenly over the gesture).
    times_s: np.ndarray | None = None


@dataclass(frozen=True)
class Trial:
    """One cycle of watch, recognise, plan: what the history keeps."""

    id: int
    time_s: float  # wall-clock time (s since the epoch)
    node: int
    is_new: bool
    arm: str
    fitness: float
    fitness_history: np.ndarray  # (k, 2): evaluations, best fitness


def _dump(a: np.ndarray) -> tuple[str, str]:
    """An array as (shape, data) JSON texts; floats round-trip exactly."""
    a = np.asarray(a, dtype=float)
    return json.dumps(list(a.shape)), json.dumps(a.ravel().tolist())


def _check_times(times_s: np.ndarray | None, m: int) -> np.ndarray | None:
    """A trajectory's times (m,), strictly increasing and finite, or None (untimed)."""
    if times_s is None:
        return None
    times = np.asarray(times_s, dtype=float)
    if times.shape != (m,) or not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
        raise KnowledgeBaseError(f"times_s must be {m} strictly increasing finite seconds, got shape {times.shape}")
    return times


def _load(shape: str, data: str) -> np.ndarray:
    return np.array(json.loads(data), dtype=float).reshape(json.loads(shape))


class KnowledgeBase:
    """Open (or create) ``<data_dir>/<file_name>``; use as a context manager or call ``close()``.

    Any thread may use it, but only one at a time (the motion process's learning thread).
    """

    def __init__(self, data_dir: str | Path, file_name: str = "knowledge.db"):
        self.path = Path(data_dir).expanduser() / file_name
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # Opened by the process's main thread, used by its learning thread: one thread at a time.
            self._db = sqlite3.connect(self.path, isolation_level=None, timeout=5.0, check_same_thread=False)
        except (OSError, sqlite3.Error) as err:
            raise KnowledgeBaseError(f"knowledge base {self.path}: cannot be opened ({err})") from err
        try:
            self._open()
        except sqlite3.DatabaseError as err:
            self._db.close()
            raise KnowledgeBaseError(f"knowledge base {self.path}: not a readable SQLite database ({err}); "
                                     "move it away to start afresh") from err
        except KnowledgeBaseError:
            self._db.close()
            raise

    def _open(self) -> None:
        db = self._db
        app_id = db.execute("PRAGMA application_id").fetchone()[0]
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if not tables and app_id == 0:
            db.execute("PRAGMA journal_mode = WAL")
            with self._transaction():
                for stmt in _SCHEMA.strip().split(";"):
                    if stmt.strip():
                        db.execute(stmt)
                db.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
                db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
        elif app_id != APPLICATION_ID or "meta" not in tables:
            raise KnowledgeBaseError(f"knowledge base {self.path}: an SQLite file that is not a Hubot knowledge "
                                     "base; refusing to touch it")
        row = db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        version = int(row[0]) if row else -1
        if version > SCHEMA_VERSION:
            raise KnowledgeBaseError(f"knowledge base {self.path}: schema version {version} is newer than this "
                                     f"code's {SCHEMA_VERSION}; upgrade the software")
        if version == 1:
            with self._transaction():  # schema 1 -> 2: trajectories gain their times (NULL: untimed)
                db.execute("ALTER TABLE nodes ADD COLUMN times_s TEXT")
                db.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(SCHEMA_VERSION),))
            version = SCHEMA_VERSION
        if version != SCHEMA_VERSION:
            raise KnowledgeBaseError(f"knowledge base {self.path}: unknown schema version {version}")
        db.execute("PRAGMA journal_mode = WAL")
        db.execute("PRAGMA synchronous = FULL")
        integrity = db.execute("PRAGMA quick_check").fetchone()[0]
        if integrity != "ok":
            raise KnowledgeBaseError(f"knowledge base {self.path}: corrupt ({integrity})")

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._db is not None:
            self._db.close()
            self._db = None

    def __enter__(self) -> "KnowledgeBase":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield self._db
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    @contextmanager
    def transaction(self) -> Iterator["KnowledgeBase"]:
        """All writes inside commit together, or not at all (one trial = one transaction)."""
        if self._db is None:
            raise KnowledgeBaseError(f"knowledge base {self.path}: closed")
        try:
            with self._transaction():
                yield self
        except sqlite3.Error as err:
            raise KnowledgeBaseError(f"knowledge base {self.path}: write failed ({err})") from err

    # -- writes (call inside transaction()) ---------------------------------------------------

    def put_array(self, name: str, array: np.ndarray) -> None:
        """Store a named array (``som_weights``, ``som_hits``, ``fsnn_weights``)."""
        self._db.execute("INSERT OR REPLACE INTO arrays VALUES (?, ?, ?)", (name, *_dump(array)))

    def put_node(self, node: int, arm: str, trajectory_rad: np.ndarray, fitness: float,
                 updated_s: float | None = None, times_s: np.ndarray | None = None) -> None:
        """Store a node's best trajectory, its fitness and its times (``updated_s`` defaults to now)."""
        shape, data = _dump(trajectory_rad)
        times = _check_times(times_s, len(np.asarray(trajectory_rad)))
        self._db.execute("INSERT OR REPLACE INTO nodes (node, arm, trajectory_rad, fitness, updated_s, times_s) "
                         "VALUES (?, ?, ?, ?, ?, ?)",
                         (int(node), arm, json.dumps({"shape": json.loads(shape), "data": json.loads(data)}),
                          float(fitness), time.time() if updated_s is None else float(updated_s),
                          None if times is None else json.dumps(times.tolist())))

    def add_trial(self, node: int, is_new: bool, arm: str, fitness: float, fitness_history: np.ndarray,
                  time_s: float | None = None) -> int:
        """Append a trial to the history (``time_s`` defaults to now); returns its id."""
        cur = self._db.execute("INSERT INTO trials (time_s, node, is_new, arm, fitness, fitness_history) "
                               "VALUES (?, ?, ?, ?, ?, ?)",
                               (time.time() if time_s is None else float(time_s), int(node), int(bool(is_new)), arm, float(fitness),
                                json.dumps(np.asarray(fitness_history, dtype=float).tolist())))
        return int(cur.lastrowid)

    def record_trial(self, *, node: int, is_new: bool, arm: str, trajectory_rad: np.ndarray, fitness: float,
                     fitness_history: np.ndarray, som_weights: np.ndarray, som_hits: np.ndarray,
                     fsnn_weights: np.ndarray, times_s: np.ndarray | None = None) -> int:
        """One trial in one transaction: the maps, the node's trajectory if it improved, the history row."""
        with self.transaction():
            self.put_array("som_weights", som_weights)
            self.put_array("som_hits", som_hits)
            self.put_array("fsnn_weights", fsnn_weights)
            best = self.node(node)
            # Trajectories of different m compare by fitness per configuration (f_p sums over m).
            per_point = fitness / max(len(np.asarray(trajectory_rad)), 1)
            if best is None or best.arm != arm or is_new \
                    or per_point < best.fitness / max(len(best.trajectory_rad), 1):
                self.put_node(node, arm, trajectory_rad, fitness, times_s=times_s)
            return self.add_trial(node, is_new, arm, fitness, fitness_history)

    # -- reads --------------------------------------------------------------------------------

    def array(self, name: str) -> np.ndarray | None:
        """A named array, or None if never stored."""
        row = self._db.execute("SELECT shape, data FROM arrays WHERE name = ?", (name,)).fetchone()
        return None if row is None else _load(*row)

    def node(self, node: int) -> NodeMotion | None:
        """A node's best trajectory, or None for a node that never had one."""
        row = self._db.execute("SELECT node, arm, trajectory_rad, fitness, updated_s, times_s FROM nodes "
                               "WHERE node = ?", (int(node),)).fetchone()
        if row is None:
            return None
        traj = json.loads(row[2])
        return NodeMotion(node=row[0], arm=row[1], trajectory_rad=np.array(traj["data"]).reshape(traj["shape"]),
                          fitness=row[3], updated_s=row[4],
                          times_s=None if row[5] is None else np.array(json.loads(row[5]), dtype=float))

    def trials(self) -> list[Trial]:
        """The whole trial history, oldest first."""
        rows = self._db.execute("SELECT id, time_s, node, is_new, arm, fitness, fitness_history FROM trials "
                                "ORDER BY id").fetchall()
        return [Trial(id=r[0], time_s=r[1], node=r[2], is_new=bool(r[3]), arm=r[4], fitness=r[5],
                      fitness_history=np.array(json.loads(r[6]), dtype=float).reshape(-1, 2)) for r in rows]
