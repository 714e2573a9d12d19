"""Knowledge base: round trip, refusals, a writer killed with SIGKILL mid-trial, which trajectory a node
keeps, one writer at a time, failed writes."""
import logging
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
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
        assert kb._db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0] == str(kbm.SCHEMA_VERSION)
        kb.record_trial(**dict(trial_values(0), node=3, is_new=True), times_s=np.linspace(0, 1, 10))
        assert kb.node(3).times_s[-1] == 1.0


def _wave_gesture():
    from evaluation.synthetic_gestures import plane_to_image
    from motion_cpu.learning.segmentation import Gesture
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

    # Planned at the demonstrated size and place (a wave is fitted smaller and moved within reach by
    # default, and the fit re-plans: tests/learning/test_placement.py).
    cfg = replace(Config(), ssga2=Ssga2Config(fit_to_limits="slow", place_for_tempo=False))
    gesture = _wave_gesture()
    with KnowledgeBase(tmp_path) as kb:
        learner = ImitationLearner(cfg, kb, (160, 120))
        first = learner.trial(gesture, "right")
        assert first.is_new and np.array_equal(kb.node(first.node).times_s, first.plan.times_s)
        stored = kb.node(first.node)
        # A tiny budget for the repeat: from the neutral pose it could not start anywhere near.
        learner.cfg = replace(cfg, ssga2=Ssga2Config(evaluations=200, population=100, fit_to_limits="slow",
                                                     place_for_tempo=False))
        second = learner.trial(gesture, "right")
        assert not second.is_new and second.node == first.node
        targets, times = gesture_targets(gesture.path_uv, gesture.timestamps_s, "right")
        f_stored = TrajectoryFitness(targets, "right", cfg.ssga2.eta)(stored.trajectory_rad[None])[0]
        # The first population holds theta^INIT itself: the search starts at the stored fitness.
        assert second.plan.history[0, 1] <= f_stored + 1e-12
        assert second.plan.fitness <= f_stored + 1e-12
        assert np.max(np.abs(second.plan.trajectory_rad - stored.trajectory_rad)) < 0.05
        assert np.allclose(second.plan.times_s, times)


# -- durability ---------------------------------------------------------------------------------

def _synchronous(kb: KnowledgeBase) -> int:
    return kb._db.execute("PRAGMA synchronous").fetchone()[0]


def test_every_connection_commits_durably(tmp_path):
    # synchronous is a per-connection setting and not stored in the file: each open must set FULL
    # (2). OFF (0) survives a kill -9 (the OS still holds the pages) but loses trials on power loss.
    with KnowledgeBase(tmp_path / "fresh") as kb:
        assert _synchronous(kb) == 2
        kb.record_trial(**trial_values(0))
    with KnowledgeBase(tmp_path / "fresh") as kb:
        assert _synchronous(kb) == 2 and len(kb.trials()) == 1
    _schema_2_file(tmp_path / "old")
    with KnowledgeBase(tmp_path / "old") as kb:
        assert _synchronous(kb) == 2


# -- which trajectory a node keeps -------------------------------------------------------------

def test_a_node_reused_for_a_new_gesture_takes_the_new_gestures_trajectory(tmp_path):
    # The SOM hands its least used node to a novel gesture: the old gesture's trajectory, however
    # good its score, is not this gesture's motion.
    with KnowledgeBase(tmp_path) as kb:
        old = trial_values(0)
        kb.record_trial(**dict(old, node=4, is_new=True), score=1e-6)
        new = trial_values(1)
        kb.record_trial(**dict(new, node=4, is_new=True, fitness=old["fitness"] * 10), score=1.0)
        assert np.array_equal(kb.node(4).trajectory_rad, new["trajectory_rad"])
        assert kb.node(4).score == 1.0
        # Without scores (eq. 7's fitness per configuration) the same holds.
        kb.record_trial(**dict(old, node=5, is_new=True))
        kb.record_trial(**dict(new, node=5, is_new=True, fitness=old["fitness"] * 10))
        assert np.array_equal(kb.node(5).trajectory_rad, new["trajectory_rad"])
        # A known gesture with a worse score keeps the stored one.
        kb.record_trial(**dict(old, node=4, is_new=False), score=2.0)
        assert np.array_equal(kb.node(4).trajectory_rad, new["trajectory_rad"])


@pytest.mark.parametrize("seed", range(5))
def test_the_score_does_not_change_with_the_gestures_size(seed):
    # The same reproduction s times larger: errors x s, joint steps x s (f_p x s, f_d x s^2).
    rng = np.random.default_rng(seed)
    m = int(rng.integers(5, 30))
    errors, traj = rng.uniform(0, 0.003, m), np.cumsum(rng.normal(0, 0.05, (m, 4)), axis=0)
    size, eta = rng.uniform(0.02, 0.3), rng.uniform(0.01, 0.2)
    base = kbm.reproduction_score(errors, traj, size, eta)
    for s in (0.25, 0.5, 2.0, 3.0):
        assert kbm.reproduction_score(errors * s, traj * s, size * s, eta) == pytest.approx(base, rel=1e-9)
    # Worse in either term is a higher score.
    assert kbm.reproduction_score(errors * 1.1, traj, size, eta) > base
    assert kbm.reproduction_score(errors, traj * 1.1, size, eta) > base
    # The step from wherever the arm was is not part of the gesture.
    assert kbm.reproduction_score(errors, traj + 0.3, size, eta) == pytest.approx(base, rel=1e-9)


def test_path_size_is_the_largest_distance_whatever_the_rotation():
    a = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    circle = np.stack([np.full(40, 0.22), 0.03 * np.cos(a), 0.5 + 0.03 * np.sin(a)], axis=1)
    assert kbm.path_size_m(circle) == pytest.approx(0.06)
    turn = np.array([[1, 0, 0], [0, np.cos(0.7), -np.sin(0.7)], [0, np.sin(0.7), np.cos(0.7)]])
    assert kbm.path_size_m(circle @ turn.T) == pytest.approx(0.06)


def _circle(radius_px: float, n: int = 60):
    from motion_cpu.learning.segmentation import Gesture

    a = np.linspace(0, 2 * np.pi, n)
    uv = np.stack([80 + radius_px * np.cos(a), 60 + radius_px * np.sin(a)], axis=1)
    return Gesture(path_uv=uv, timestamps_s=np.arange(n) / 30.0, first_frame=0, last_frame=n - 1)


def _planned_at_full_size():
    from dataclasses import replace

    from common.config import Config
    from common.config.learning import Ssga2Config

    # Starts around theta^INIT only (eq. 6): both circles then land in the same basin, so the score
    # compares the same reproduction at two sizes. With the uniform pool the small circle found a
    # smoother basin of its own (f_d 0.13 against 0.21), which the size-free score rightly prefers.
    # No size floor: the two circles are to be drawn at their two sizes (by default both at least 21 cm).
    return replace(Config(), ssga2=Ssga2Config(fit_to_limits="slow", init_uniform_share=0.0, min_size_cm=0.0))


def test_a_larger_faithful_reproduction_is_not_replaced_by_a_smaller_one(tmp_path):
    from motion_cpu.learning.learner import ImitationLearner

    with KnowledgeBase(tmp_path) as kb:
        learner = ImitationLearner(_planned_at_full_size(), kb, (160, 120))
        large = learner.trial(_circle(30), "right")
        small = learner.trial(_circle(15), "right")
        assert small.node == large.node and not small.is_new
        m_large, m_small = len(large.plan.trajectory_rad), len(small.plan.trajectory_rad)
        assert max(large.plan.mean_error_m, small.plan.mean_error_m) < 1e-4  # both reach their targets
        # What eq. 7 per configuration said, and why it was unfair: the smaller one "wins".
        assert small.plan.fitness / m_small < 0.5 * large.plan.fitness / m_large
        assert np.array_equal(kb.node(large.node).trajectory_rad, large.plan.trajectory_rad)


def test_a_worse_reproduction_never_replaces_a_better_one(tmp_path):
    from motion_cpu.learning.learner import ImitationLearner
    from motion_cpu.planning.fitness import TrajectoryFitness
    from motion_cpu.planning.targets import gesture_targets

    cfg = _planned_at_full_size()
    rng = np.random.default_rng(3)
    with KnowledgeBase(tmp_path) as kb:
        learner = ImitationLearner(cfg, kb, (160, 120))
        first = learner.trial(_circle(30), "right")
        good = kb.node(first.node)
        for radius in (30, 15, 45):  # the same gesture, and smaller and larger ones
            gesture = _circle(radius)
            targets, _ = gesture_targets(gesture.path_uv, gesture.timestamps_s, "right", config=cfg.ssga2)
            for k in range(3):
                plan = learner.trial(gesture, "right").plan
                worse = plan.trajectory_rad + rng.normal(0, 0.02 * (k + 1), plan.trajectory_rad.shape)
                fit = TrajectoryFitness(targets, "right", cfg.ssga2.eta)
                score = kbm.reproduction_score(fit.errors_m(worse), worse, kbm.path_size_m(targets), cfg.ssga2.eta)
                kept = kb.node(first.node)
                assert score > kept.score
                kb.record_trial(node=first.node, is_new=False, arm="right", trajectory_rad=worse,
                                fitness=float(fit(worse[None])[0]), fitness_history=plan.history,
                                som_weights=learner.som.weights, som_hits=learner.som.hits,
                                fsnn_weights=learner.fsnn.weights, score=score)
                assert np.array_equal(kb.node(first.node).trajectory_rad, kept.trajectory_rad)
        assert kb.node(first.node).score <= good.score


def _schema_2_file(data_dir: Path) -> None:
    data_dir.mkdir(parents=True, exist_ok=True)
    db = sqlite3.connect(data_dir / "knowledge.db")
    db.executescript("""
        CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
        CREATE TABLE arrays (name TEXT PRIMARY KEY, shape TEXT NOT NULL, data TEXT NOT NULL);
        CREATE TABLE nodes (node INTEGER PRIMARY KEY, arm TEXT NOT NULL, trajectory_rad TEXT NOT NULL,
                            fitness REAL NOT NULL, updated_s REAL NOT NULL, times_s TEXT);
        CREATE TABLE trials (id INTEGER PRIMARY KEY AUTOINCREMENT, time_s REAL NOT NULL, node INTEGER NOT NULL,
                             is_new INTEGER NOT NULL, arm TEXT NOT NULL, fitness REAL NOT NULL,
                             fitness_history TEXT NOT NULL);
        INSERT INTO meta VALUES ('schema_version', '2');
        INSERT INTO nodes VALUES (3, 'right', '{"shape": [2, 4], "data": [0, 0, 0, 0.3, 0.1, 0, 0, 0.3]}', 0.5, 1.0,
                                  '[0.0, 1.0]');
    """)
    db.execute(f"PRAGMA application_id = {kbm.APPLICATION_ID}")
    db.commit()
    db.close()


def test_schema_2_file_is_migrated_and_its_nodes_compare_by_fitness_until_scored(tmp_path):
    _schema_2_file(tmp_path)
    with KnowledgeBase(tmp_path) as kb:
        node = kb.node(3)
        assert node.score is None and np.array_equal(node.times_s, [0.0, 1.0]) and node.fitness == 0.5
        version = kb._db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0]
        assert version == str(kbm.SCHEMA_VERSION)
        v = dict(trial_values(0), node=3, is_new=False)  # 10 configurations
        kb.record_trial(**dict(v, fitness=6.0), score=0.1)  # 0.6 per configuration against 0.25: kept
        assert kb.node(3).score is None
        kb.record_trial(**dict(v, fitness=2.0), score=0.1)  # 0.2 per configuration: replaced, scored
        assert kb.node(3).score == 0.1
        kb.record_trial(**dict(v, fitness=0.1), score=0.2)  # scored now: the score decides
        assert kb.node(3).score == 0.1


# -- one writer at a time ------------------------------------------------------------------------

class _Holder:
    """kb_writer.py in ``hold`` mode: a real process holding the knowledge base open as motion does."""

    def __init__(self, data_dir: Path, commits: int, prefix: list[str] | None = None) -> None:
        env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
        argv = [*(prefix or []), sys.executable, str(WRITER), str(data_dir), str(commits), "hold"]
        self.proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, env=env)

    def line(self) -> str:
        return _read_line(self.proc, 60.0)

    def trial(self) -> list[str]:
        """One more trial; the lines it printed up to its outcome."""
        self.proc.stdin.write("go\n")
        self.proc.stdin.flush()
        lines = [self.line()]
        while not lines[-1].startswith(("committed", "lost")):
            if self.proc.poll() is not None:
                raise AssertionError(f"the holder exited ({self.proc.returncode}): {self.proc.stderr.read()[-2000:]}")
            lines.append(self.line())
        return lines

    def close(self) -> tuple[int, str]:
        """End it (stdin closed); its exit code and stderr."""
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        err = self.proc.stderr.read()
        for f in (self.proc.stdout, self.proc.stderr, self.proc.stdin):
            if not f.closed:
                f.close()
        return self.proc.returncode, err


def test_a_second_writer_is_refused_while_the_first_lives_even_after_kill_9(tmp_path):
    holder = _Holder(tmp_path, 1)
    try:
        assert [holder.line(), holder.line()] == ["committed 1", "holding"]
        with pytest.raises(kbm.DataDirBusy) as err:
            KnowledgeBase(tmp_path, lock=True)
        assert f"pid {holder.proc.pid}" in str(err.value) and "\n" not in str(err.value)
        with KnowledgeBase(tmp_path) as reader:  # reading needs no lock
            assert len(reader.trials()) == 1
        assert holder.trial() == ["committed 2"]
        holder.proc.send_signal(signal.SIGKILL)
        assert holder.proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        holder.close()
    # The kernel dropped the lock with the process: no stale lock to clear by hand.
    with KnowledgeBase(tmp_path, lock=True) as kb:
        assert [t.id for t in kb.trials()] == [1, 2]


# -- failed writes ----------------------------------------------------------------------------------

def test_a_failed_write_is_one_line_an_event_and_a_counted_loss(tmp_path, caplog):
    from dataclasses import replace

    from common.config import Config
    from common.config.learning import Ssga2Config
    from motion_cpu.learning.learner import ImitationLearner

    cfg = replace(Config(), ssga2=Ssga2Config(evaluations=300, population=50))
    reports: list[str] = []
    with KnowledgeBase(tmp_path, lock=True, on_write_failed=reports.append) as kb:
        learner = ImitationLearner(cfg, kb, (160, 120))
        assert learner.trial(_wave_gesture(), "right").trial_id == 1
        kb._db.execute("PRAGMA query_only = ON")  # every write now fails as on a read-only disk
        caplog.clear()
        caplog.set_level(logging.INFO)
        lost = learner.trial(_wave_gesture(), "right")  # no exception: the robot still reproduces it
        assert lost.trial_id == 0 and lost.plan.trajectory_rad.shape[1] == 4
        assert kb.lost_trials == 1 and kb.failed_writes == 1
        assert len(reports) == 1 and "\n" not in reports[0]
        assert "readonly" in reports[0] and "not remembered" in reports[0] and "1 lost" in reports[0]
        errors = [r for r in caplog.records if r.levelno >= logging.WARNING]
        assert [r.getMessage() for r in errors] == reports and all(r.exc_info is None for r in errors)
        kb._db.execute("PRAGMA query_only = OFF")
        assert learner.trial(_wave_gesture(), "right").trial_id == 2  # the base works again
    with KnowledgeBase(tmp_path) as kb:
        assert [t.id for t in kb.trials()] == [1, 2]
    # Without a report callback a failed write is an exception, as for any library user.
    with KnowledgeBase(tmp_path) as kb:
        kb._db.execute("PRAGMA query_only = ON")
        with pytest.raises(KnowledgeBaseError, match="write failed"):
            kb.record_trial(**trial_values(5))


def _unprivileged() -> list[str]:
    """A command prefix under which file permissions apply (root's writes ignore them)."""
    if os.geteuid() != 0:
        return []
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("running as root without setpriv: no user for whom a directory is read-only")
    return [setpriv, "--reuid=65534", "--regid=65534", "--clear-groups"]


def test_a_read_only_data_directory_loses_trials_without_a_traceback():
    # Read-only files in a read-only directory, as the motion process finds them after its data
    # directory was made read-only: SQLite opens the base read-only (its -wal and -shm files are
    # there, kept by this test's own connection as by a crashed run), reads work, writes fail.
    prefix = _unprivileged()
    base = Path(tempfile.mkdtemp(prefix="hubot-ro-"))  # not under pytest's root-only tmp
    data = base / "data"
    try:
        os.chmod(base, 0o755)
        with KnowledgeBase(data) as kb:
            kb.record_trial(**trial_values(0))
            if not prefix:  # root-owned 0644 files in a 0755 directory are read-only for the other user
                for f in data.iterdir():
                    f.chmod(0o444)
                data.chmod(0o555)
            holder = _Holder(data, 0, prefix)
            try:
                assert holder.line() == "holding"
                lines = holder.trial()
                assert len(lines) == 2 and lines[0].startswith("failed ") and lines[1] == "lost 1", lines
                assert "readonly" in lines[0] and "not remembered" in lines[0]
                assert holder.trial()[-1] == "lost 2"  # still running, still counting
            finally:
                code, err = holder.close()
            assert code == 0 and "Traceback" not in err, err
            assert len(err.strip().splitlines()) == 2  # one log line per failed write
            assert len(kb.trials()) == 1
    finally:
        data.chmod(0o755)
        for f in data.iterdir():
            f.chmod(0o644)
        shutil.rmtree(base)
