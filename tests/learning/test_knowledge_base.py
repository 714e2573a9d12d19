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


@pytest.mark.parametrize("commits,mode", [(1, "explicit"), (7, "explicit"), (3, "record")])
def test_sigkill_mid_trial_loses_only_that_trial(tmp_path, commits, mode):
    # "record": killed inside record_trial, which must be atomic on its own (no caller transaction).
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).resolve().parents[2]),
                                                       os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, str(WRITER), str(tmp_path), str(commits), mode], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)
    try:
        lines = [_read_line(proc, 60.0) for _ in range(commits + 1)]
        assert lines[:commits] == [f"committed {i + 1}" for i in range(commits)]
        assert lines[-1] == f"mid {commits}"  # the child is half-way through a trial now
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


def test_times_round_trip_and_untimed_nodes(tmp_path):
    with KnowledgeBase(tmp_path) as kb:
        v = trial_values(0)
        times = np.linspace(0.0, 2.4, len(v["trajectory_rad"])) ** 1.2
        kb.record_trial(**v, times_s=times)
        kb.record_trial(**dict(trial_values(1), node=5, is_new=True))
        with pytest.raises(KnowledgeBaseError, match="times_s"):
            kb.record_trial(**dict(trial_values(2), node=6), times_s=times[::-1])
        assert kb.node(6) is None  # the refused trial left nothing
    with KnowledgeBase(tmp_path) as kb:
        assert np.array_equal(kb.node(v["node"]).times_s, times)
        assert kb.node(5).times_s is None


def test_a_better_trajectory_of_another_length_replaces_by_fitness_per_configuration(tmp_path):
    with KnowledgeBase(tmp_path) as kb:
        v = trial_values(0)  # 10 configurations
        kb.record_trial(**v)
        longer = np.vstack([v["trajectory_rad"], v["trajectory_rad"]])  # 20 configurations
        kb.record_trial(**dict(v, is_new=False, trajectory_rad=longer, fitness=1.5 * v["fitness"]))
        assert len(kb.node(v["node"]).trajectory_rad) == 20  # 1.5x the fitness over 2x the points: better
        kb.record_trial(**dict(v, is_new=False, fitness=0.8 * v["fitness"]))
        assert len(kb.node(v["node"]).trajectory_rad) == 20  # 0.8 over 10 points is worse than 1.5 over 20


def test_schema_1_file_is_migrated(tmp_path):
    db = sqlite3.connect(tmp_path / "knowledge.db")
    db.executescript("""
        CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
        CREATE TABLE arrays (name TEXT PRIMARY KEY, shape TEXT NOT NULL, data TEXT NOT NULL);
        CREATE TABLE nodes (node INTEGER PRIMARY KEY, arm TEXT NOT NULL, trajectory_rad TEXT NOT NULL,
                            fitness REAL NOT NULL, updated_s REAL NOT NULL);
        CREATE TABLE trials (id INTEGER PRIMARY KEY AUTOINCREMENT, time_s REAL NOT NULL, node INTEGER NOT NULL,
                             is_new INTEGER NOT NULL, arm TEXT NOT NULL, fitness REAL NOT NULL,
                             fitness_history TEXT NOT NULL);
        INSERT INTO meta VALUES ('schema_version', '1');
        INSERT INTO nodes VALUES (3, 'right', '{"shape": [2, 4], "data": [0, 0, 0, 0.3, 0.1, 0, 0, 0.3]}', 0.5, 1.0);
    """)
    db.execute(f"PRAGMA application_id = {kbm.APPLICATION_ID}")
    db.commit()
    db.close()
    with KnowledgeBase(tmp_path) as kb:
        node = kb.node(3)
        assert node.times_s is None and node.trajectory_rad.shape == (2, 4) and node.fitness == 0.5
        assert kb._db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0] == "2"
        kb.record_trial(**dict(trial_values(0), node=3, is_new=True), times_s=np.linspace(0, 1, 10))
        assert kb.node(3).times_s[-1] == 1.0


def _wave_gesture():
    from evaluation.synthetic_gestures import plane_to_image
    from motion_cpu.behaviour.segmentation import Gesture
    from sim.gesture_library import generate

    uv = plane_to_image(generate("wave"))
    return Gesture(path_uv=uv, timestamps_s=100.0 + np.arange(len(uv)) / 30.0, first_frame=0, last_frame=len(uv) - 1)


def test_a_trial_on_a_known_node_starts_from_its_stored_trajectory(tmp_path):
    # Eq. 6 end to end: the second showing of a gesture plans from the node's best trajectory.
    from dataclasses import replace

    from common.config import Config
    from common.config.learning import Ssga2Config
    from motion_cpu.learning.learner import ImitationLearner
    from motion_cpu.planning.fitness import TrajectoryFitness
    from motion_cpu.planning.targets import gesture_targets

    # Planned at the demonstrated size (a wave is fitted smaller by default, and the fit re-plans).
    cfg = replace(Config(), ssga2=Ssga2Config(fit_to_limits="slow"))
    gesture = _wave_gesture()
    with KnowledgeBase(tmp_path) as kb:
        learner = ImitationLearner(cfg, kb, (160, 120))
        first = learner.trial(gesture, "right")
        assert first.is_new and np.array_equal(kb.node(first.node).times_s, first.plan.times_s)
        stored = kb.node(first.node)
        # A tiny budget for the repeat: from the neutral pose it could not start anywhere near.
        learner.cfg = replace(cfg, ssga2=Ssga2Config(evaluations=200, population=100, fit_to_limits="slow"))
        second = learner.trial(gesture, "right")
        assert not second.is_new and second.node == first.node
        targets, times = gesture_targets(gesture.path_uv, gesture.timestamps_s, "right")
        f_stored = TrajectoryFitness(targets, "right", cfg.ssga2.eta)(stored.trajectory_rad[None])[0]
        # The first population holds theta^INIT itself: the search starts at the stored fitness.
        assert second.plan.history[0, 1] <= f_stored + 1e-12
        assert second.plan.fitness <= f_stored + 1e-12
        assert np.max(np.abs(second.plan.trajectory_rad - stored.trajectory_rad)) < 0.05
        assert np.allclose(second.plan.times_s, times)
