"""Knowledge base: round trip, refusals, and a writer killed with SIGKILL mid-trial."""
import os
import signal
import sqlite3
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from common.errors import KnowledgeBaseError
from motion_cpu.learning import knowledge_base as kbm
from motion_cpu.learning.knowledge_base import KnowledgeBase

sys.path.insert(0, str(Path(__file__).parent))
from kb_writer import trial_values  # noqa: E402

WRITER = Path(__file__).parent / "kb_writer.py"


def test_round_trip_and_best_trajectory_kept(tmp_path):
    with KnowledgeBase(tmp_path / "new" / "dir") as kb:
        v = trial_values(0)
        first = kb.record_trial(**v)
        worse = dict(trial_values(1), node=v["node"], fitness=v["fitness"] + 1.0, is_new=False)
        second = kb.record_trial(**worse)
        assert (first, second) == (1, 2)
    with KnowledgeBase(tmp_path / "new" / "dir") as kb:
        node = kb.node(v["node"])
        assert np.array_equal(node.trajectory_rad, v["trajectory_rad"])  # the worse trial did not replace it
        assert node.fitness == v["fitness"]
        trials = kb.trials()
        assert [t.fitness for t in trials] == [v["fitness"], v["fitness"] + 1.0]
        assert np.array_equal(trials[0].fitness_history, v["fitness_history"])
        assert np.array_equal(kb.array("som_weights"), worse["som_weights"])
        assert kb.node(9) is None and kb.array("nothing") is None


def test_failed_transaction_leaves_nothing(tmp_path):
    with KnowledgeBase(tmp_path) as kb:
        with pytest.raises(RuntimeError):
            with kb.transaction():
                kb.add_trial(1, True, "right", 0.5, np.zeros((1, 2)))
                raise RuntimeError("planner crashed")
        assert kb.trials() == []


def test_corrupt_file_is_an_error_and_is_not_replaced(tmp_path):
    path = tmp_path / "knowledge.db"
    garbage = b"this is not a database" * 200
    path.write_bytes(garbage)
    with pytest.raises(KnowledgeBaseError, match="not a readable SQLite"):
        KnowledgeBase(tmp_path)
    assert path.read_bytes() == garbage


def test_other_sqlite_file_is_refused(tmp_path):
    db = sqlite3.connect(tmp_path / "knowledge.db")
    db.execute("CREATE TABLE photos (id INTEGER)")
    db.commit()
    db.close()
    with pytest.raises(KnowledgeBaseError, match="not a Hubot knowledge base"):
        KnowledgeBase(tmp_path)


def test_newer_schema_is_refused(tmp_path):
    KnowledgeBase(tmp_path).close()
    db = sqlite3.connect(tmp_path / "knowledge.db")
    db.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(kbm.SCHEMA_VERSION + 1),))
    db.commit()
    db.close()
    with pytest.raises(KnowledgeBaseError, match="newer"):
        KnowledgeBase(tmp_path)


def test_wal_mode(tmp_path):
    with KnowledgeBase(tmp_path) as kb:
        assert kb._db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def _read_line(proc: subprocess.Popen, timeout_s: float) -> str:
    """One stdout line from the child, waiting at most ``timeout_s``."""
    out: list[str] = []
    reader = threading.Thread(target=lambda: out.append(proc.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout_s)
    if not out:
        raise AssertionError("writer process said nothing before the deadline")
    return out[0].strip()


@pytest.mark.parametrize("commits", [1, 7])
def test_sigkill_mid_trial_loses_only_that_trial(tmp_path, commits):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).resolve().parents[2]),
                                                       os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, str(WRITER), str(tmp_path), str(commits)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)
    try:
        lines = [_read_line(proc, 60.0) for _ in range(commits + 1)]
        assert lines[:commits] == [f"committed {i + 1}" for i in range(commits)]
        assert lines[-1] == f"mid {commits}"  # the child is inside an open transaction now
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stdin.close()
    with KnowledgeBase(tmp_path) as kb:
        trials = kb.trials()
        assert [t.id for t in trials] == list(range(1, commits + 1))
        for n, t in enumerate(trials):
            v = trial_values(n)
            assert (t.node, t.is_new, t.arm, t.fitness) == (v["node"], v["is_new"], v["arm"], v["fitness"])
            assert np.array_equal(t.fitness_history, v["fitness_history"])
        for node in range(10):
            latest = [n for n in range(commits) if trial_values(n)["node"] == node]
            got = kb.node(node)
            if not latest:
                assert got is None  # the killed trial's node write did not survive
                continue
            assert np.array_equal(got.trajectory_rad, trial_values(latest[-1])["trajectory_rad"])
            assert got.fitness == trial_values(latest[-1])["fitness"]
        assert np.array_equal(kb.array("som_weights"), trial_values(commits - 1)["som_weights"])
        # The reopened base takes new trials.
        assert kb.record_trial(**trial_values(commits)) == commits + 1
