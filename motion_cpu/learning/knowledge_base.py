"""The knowledge base: SOM and FSNN weights, each node's best trajectory, and the trial history.

One SQLite file in the motion data directory, in WAL mode with synchronous=FULL, one
transaction per trial: a ``kill -9`` at any moment loses at most the trial in progress.
A file that is not a database, or was written by a newer schema, raises
:class:`KnowledgeBaseError`; it is never silently replaced. Older schemas (1: trajectories
without times; 2: nodes without a size-free score) are migrated in place, in one transaction,
on opening. The process that writes trials holds an exclusive lock on the data directory
(:class:`DataDirLock`) for as long as it has the file open, so ``hubot kb reset`` and
``import`` refuse instead of deleting a file that is still being written.
"""
from __future__ import annotations

import errno
import fcntl
import json
import logging
import math
import os
import sqlite3
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from common.errors import KnowledgeBaseError

log = logging.getLogger(__name__)

SCHEMA_VERSION = 3  # 2: nodes.times_s (the timed configurations of a trajectory); 3: nodes.score
APPLICATION_ID = 0x48554254  # "HUBT", in the SQLite header, so other SQLite files are told apart

_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE arrays (name TEXT PRIMARY KEY, shape TEXT NOT NULL, data TEXT NOT NULL);
CREATE TABLE nodes (node INTEGER PRIMARY KEY, arm TEXT NOT NULL, trajectory_rad TEXT NOT NULL,
                    fitness REAL NOT NULL, updated_s REAL NOT NULL, times_s TEXT, score REAL);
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
    #: The size-free score that decides replacement (:func:`reproduction_score`; None: stored
    #: before schema 3 or by a caller that gave none).
    score: float | None = None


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


#: The gesture size (m) at which a score equals eq. 7's fitness per configuration: a gesture a
#: hand across (docs/learning.md, "Which trajectory a node keeps"); it only sets how f_p and f_d weigh.
REFERENCE_SIZE_M = 0.1
#: A target path smaller than this (m) is scored as if it were this big: a hand that hardly
#: moved has no size to compare by, and the score must stay finite.
MIN_SIZE_M = 0.005


def path_size_m(points_m: np.ndarray) -> float:
    """A path's size: the largest distance between two of its points (m), whatever its rotation or sampling."""
    p = np.asarray(points_m, dtype=float).reshape(-1, 3)
    return max((float(np.linalg.norm(p - q, axis=1).max()) for q in p), default=0.0)


def reproduction_score(errors_m: np.ndarray, trajectory_rad: np.ndarray, size_m: float, eta: float) -> float:
    """How well a trajectory reproduces its own demonstration, whatever the gesture's size (lower is better).

    Eq. 7 per configuration, (f_p + eta f_d) / m, grows with the gesture: drawn s times larger and
    reproduced as well, the end-effector errors grow with s and so do the joint steps (the arm's
    kinematics are close to linear over a gesture), so f_p grows with s and f_d with s^2. Once
    the arm reaches the targets only eta f_d / m is left: a 30 px circle scored 0.00084, a 15 px
    one 0.00018, and each smaller repetition replaced a larger one. Here each term is divided by
    its own growth, s = L / REFERENCE_SIZE_M, with L = ``size_m`` the size of the targets the
    trajectory was planned for (:func:`path_size_m`, after any shrinking): the score is the
    fitness per configuration the same reproduction would have at REFERENCE_SIZE_M, i.e. the
    mean error relative to the size plus eta f_d relative to the size squared, weighed against
    each other as eq. 7 weighs them at that size. f_d counts only the steps between the
    trajectory's own configurations: the first step, from wherever the arm happened to be, says
    nothing about the gesture.
    """
    traj = np.asarray(trajectory_rad, dtype=float)
    steps = np.diff(traj, axis=0)
    f_p = float(np.sum(np.asarray(errors_m, dtype=float)))
    f_d = float(np.einsum("kj,kj->", steps, steps))
    s = max(float(size_m), MIN_SIZE_M) / REFERENCE_SIZE_M
    return (f_p / s + float(eta) * f_d / (s * s)) / max(len(traj), 1)


class DataDirBusy(KnowledgeBaseError):
    """The data directory's lock is held by another process (``holder`` names it when the system can)."""

    def __init__(self, message: str, holder: str | None) -> None:
        super().__init__(message)
        self.holder = holder


def lock_holder(path: str | Path) -> str | None:
    """``pid N (command)`` of the process holding a ``flock`` on ``path``, from /proc/locks; None if unknown."""
    try:
        st = os.stat(path)
        lines = Path("/proc/locks").read_text().splitlines()
    except OSError:
        return None
    key = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    for line in lines:
        fields = line.split()  # "1: FLOCK  ADVISORY  WRITE 12345 00:2d:1234567 0 EOF" (waiters have "->")
        if len(fields) >= 6 and fields[1] == "FLOCK" and fields[5] == key:
            pid = fields[4]
            try:
                argv = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
            except OSError:
                argv = []
            cmd = " ".join(os.path.basename(a) if "/" in a else a for a in argv[:3] if a)  # python -m motion_cpu.main
            return f"pid {pid}" + (f" ({cmd})" if cmd else "")
    return None


class DataDirLock:
    """An exclusive ``flock`` on the data directory, held while a process may write the knowledge base.

    The motion process holds it for its lifetime; ``hubot kb reset`` and ``import`` take it before
    touching the files, so neither deletes or fills a knowledge base that a running process still
    writes through its open handle (those trials would go to a deleted file, silently). The kernel
    drops the lock when its holder exits, even on ``kill -9``, so it never goes stale. It is taken on
    the directory itself, not a file in it: that works on a read-only directory too, and no reset or
    tidy-up can delete the lock from under its holder.
    """

    def __init__(self, data_dir: str | Path) -> None:
        self.path = Path(data_dir).expanduser()
        self._fd: int | None = None

    def acquire(self) -> "DataDirLock":
        """Take the lock without waiting; :class:`DataDirBusy` if another process holds it."""
        if self._fd is not None:
            return self
        try:
            fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        except OSError as err:
            raise KnowledgeBaseError(f"{self.path}: cannot be opened to lock it ({err.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            os.close(fd)
            if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                holder = lock_holder(self.path)
                raise DataDirBusy(f"{self.path} is in use by {holder or 'another process'}", holder) from None
            raise KnowledgeBaseError(f"{self.path}: cannot be locked ({err.strerror})") from None
        self._fd = fd
        return self

    def release(self) -> None:
        """Drop the lock (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)  # closing the only descriptor releases the flock
            self._fd = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def __enter__(self) -> "DataDirLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


class KnowledgeBase:
    """Open (or create) ``<data_dir>/<file_name>``; use as a context manager or call ``close()``.

    Any thread may use it, but only one at a time (the motion process's learning thread).
    ``lock=True`` holds the data directory's :class:`DataDirLock` until ``close()`` (the motion
    process; :class:`DataDirBusy` if another process holds it). ``on_write_failed`` makes a failed
    write (a read-only or full disk) a report instead of an exception: it is rolled back, logged
    in one line, counted (``failed_writes``; ``lost_trials`` for trials) and passed to the callback
    as that line, and the caller carries on; without one, a failed write raises KnowledgeBaseError.
    """

    def __init__(self, data_dir: str | Path, file_name: str = "knowledge.db", *, lock: bool = False,
                 on_write_failed: Callable[[str], None] | None = None):
        self.path = Path(data_dir).expanduser() / file_name
        self.on_write_failed = on_write_failed
        self.failed_writes = 0
        self.lost_trials = 0
        self._db: sqlite3.Connection | None = None
        self._lock = DataDirLock(self.path.parent)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise KnowledgeBaseError(f"knowledge base {self.path}: cannot be opened ({err})") from err
        if lock:
            try:
                self._lock.acquire()
            except DataDirBusy as err:
                holder = err.holder or "another process"
                raise DataDirBusy(f"knowledge base {self.path}: its directory is held by {holder}, which writes it "
                                  "(another motion process, or `hubot kb reset`/`import`); one writer at a time: "
                                  "stop it, or set another motion.data_dir", err.holder) from None
        try:
            # Opened by the process's main thread, used by its learning thread: one thread at a time.
            self._db = sqlite3.connect(self.path, isolation_level=None, timeout=5.0, check_same_thread=False)
        except sqlite3.Error as err:
            self._lock.release()
            raise KnowledgeBaseError(f"knowledge base {self.path}: cannot be opened ({err})") from err
        try:
            self._open()
        except sqlite3.DatabaseError as err:
            self.close()
            if "readonly" in str(err):
                raise KnowledgeBaseError(f"knowledge base {self.path}: read-only ({err}); make the file and "
                                         "motion.data_dir writable by this user") from None
            raise KnowledgeBaseError(f"knowledge base {self.path}: not a readable SQLite database ({err}); "
                                     "move it away to start afresh") from err
        except KnowledgeBaseError:
            self.close()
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
        if version in (1, 2):
            with self._transaction():
                if version == 1:  # schema 1 -> 2: trajectories gain their times (NULL: untimed)
                    db.execute("ALTER TABLE nodes ADD COLUMN times_s TEXT")
                # 2 -> 3: nodes gain their size-free score (NULL: compared by fitness per configuration once)
                db.execute("ALTER TABLE nodes ADD COLUMN score REAL")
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
        """Close the file, then drop the data directory's lock if held (idempotent)."""
        if self._db is not None:
            self._db.close()
            self._db = None
        self._lock.release()

    def __enter__(self) -> "KnowledgeBase":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield self._db
            self._db.execute("COMMIT")
        except BaseException:
            if self._db.in_transaction:  # SQLite may have rolled back by itself (a full disk)
                self._db.execute("ROLLBACK")
            raise

    def _write_failed(self, err: sqlite3.Error, lost: str) -> None:
        """A write was rolled back: raise, or (with ``on_write_failed``) log one line, count it and report it."""
        self.failed_writes += 1
        message = f"knowledge base {self.path}: write failed ({err}); {lost}"
        if self.on_write_failed is None:
            raise KnowledgeBaseError(message) from err
        log.error("%s", message)
        self.on_write_failed(message)

    @contextmanager
    def transaction(self) -> Iterator["KnowledgeBase"]:
        """All writes inside commit together, or not at all (one trial = one transaction).

        A failed write raises KnowledgeBaseError, or with ``on_write_failed`` is reported and the
        block is left as if it had ended (nothing of it stored).
        """
        if self._db is None:
            raise KnowledgeBaseError(f"knowledge base {self.path}: closed")
        try:
            with self._transaction():
                yield self
        except sqlite3.Error as err:
            self._write_failed(err, "nothing of it is stored")

    # -- writes (call inside transaction()) ---------------------------------------------------

    def put_array(self, name: str, array: np.ndarray) -> None:
        """Store a named array (``som_weights``, ``som_hits``, ``fsnn_weights``)."""
        self._db.execute("INSERT OR REPLACE INTO arrays VALUES (?, ?, ?)", (name, *_dump(array)))

    def put_node(self, node: int, arm: str, trajectory_rad: np.ndarray, fitness: float,
                 updated_s: float | None = None, times_s: np.ndarray | None = None,
                 score: float | None = None) -> None:
        """Store a node's best trajectory, its fitness, times and score (``updated_s`` defaults to now)."""
        shape, data = _dump(trajectory_rad)
        times = _check_times(times_s, len(np.asarray(trajectory_rad)))
        if score is not None and not math.isfinite(score):
            raise KnowledgeBaseError(f"score must be a finite number, got {score!r}")
        self._db.execute("INSERT OR REPLACE INTO nodes (node, arm, trajectory_rad, fitness, updated_s, times_s, "
                         "score) VALUES (?, ?, ?, ?, ?, ?, ?)",
                         (int(node), arm, json.dumps({"shape": json.loads(shape), "data": json.loads(data)}),
                          float(fitness), time.time() if updated_s is None else float(updated_s),
                          None if times is None else json.dumps(times.tolist()),
                          None if score is None else float(score)))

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
                     fsnn_weights: np.ndarray, times_s: np.ndarray | None = None,
                     score: float | None = None) -> int:
        """One trial in one transaction: the maps, the node's trajectory if it is better, the history row.

        Returns the trial's id, or 0 when the write failed and ``on_write_failed`` took the report
        (the trial is lost and counted in ``lost_trials``; ids start at 1).
        """
        if self._db is None:
            raise KnowledgeBaseError(f"knowledge base {self.path}: closed")
        try:
            with self._transaction():
                self.put_array("som_weights", som_weights)
                self.put_array("som_hits", som_hits)
                self.put_array("fsnn_weights", fsnn_weights)
                best = self.node(node)
                # A node the SOM hands to a new gesture (is_new) holds another gesture's motion: replaced.
                if best is None or best.arm != arm or is_new or self._better(score, fitness, trajectory_rad, best):
                    self.put_node(node, arm, trajectory_rad, fitness, times_s=times_s, score=score)
                return self.add_trial(node, is_new, arm, fitness, fitness_history)
        except sqlite3.Error as err:
            self.lost_trials += 1
            self._write_failed(err, f"the trial on node {int(node)} is not remembered "
                                    f"({self.lost_trials} lost since start)")
            return 0

    @staticmethod
    def _better(score: float | None, fitness: float, trajectory_rad: np.ndarray, best: NodeMotion) -> bool:
        """Whether a trial's trajectory beats the node's stored one.

        By the size-free :func:`reproduction_score` when both have one; otherwise (a node stored
        before schema 3, or a caller that passes no score) by eq. 7's fitness per configuration.
        """
        if score is not None and best.score is not None:
            return score < best.score
        return fitness / max(len(np.asarray(trajectory_rad)), 1) < best.fitness / max(len(best.trajectory_rad), 1)

    # -- reads --------------------------------------------------------------------------------

    def array(self, name: str) -> np.ndarray | None:
        """A named array, or None if never stored."""
        row = self._db.execute("SELECT shape, data FROM arrays WHERE name = ?", (name,)).fetchone()
        return None if row is None else _load(*row)

    def node(self, node: int) -> NodeMotion | None:
        """A node's best trajectory, or None for a node that never had one."""
        row = self._db.execute("SELECT node, arm, trajectory_rad, fitness, updated_s, times_s, score FROM nodes "
                               "WHERE node = ?", (int(node),)).fetchone()
        if row is None:
            return None
        traj = json.loads(row[2])
        return NodeMotion(node=row[0], arm=row[1], trajectory_rad=np.array(traj["data"]).reshape(traj["shape"]),
                          fitness=row[3], updated_s=row[4],
                          times_s=None if row[5] is None else np.array(json.loads(row[5]), dtype=float),
                          score=row[6])

    def trials(self) -> list[Trial]:
        """The whole trial history, oldest first."""
        rows = self._db.execute("SELECT id, time_s, node, is_new, arm, fitness, fitness_history FROM trials "
                                "ORDER BY id").fetchall()
        return [Trial(id=r[0], time_s=r[1], node=r[2], is_new=bool(r[3]), arm=r[4], fitness=r[5],
                      fitness_history=np.array(json.loads(r[6]), dtype=float).reshape(-1, 2)) for r in rows]
