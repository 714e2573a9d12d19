"""``hubot kb``: export -> reset -> import gives back the same knowledge; bad files give one clear line;
import reads a bounded amount and only known keys; reset and import refuse while motion runs."""
from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from common.config import load_config
from hubot import kb as kbtool
from motion_cpu.learning.knowledge_base import KnowledgeBase


def _cfg(data_dir):
    return load_config(overrides=[f'motion.data_dir="{data_dir}"'], environ={})


def _fill(data_dir, trials: int = 4) -> None:
    """A knowledge base written through the motion process's own API (seeded values)."""
    rng = np.random.default_rng(7)
    with KnowledgeBase(data_dir) as kb:
        for n in range(trials):
            kb.record_trial(node=n % 3, is_new=n < 3, arm="right", trajectory_rad=rng.uniform(-1, 1, (10, 4)),
                            **({"times_s": np.linspace(0.0, 2.5, 10)} if n == 1 else {}),
                            fitness=1.0 / (n + 2), fitness_history=np.array([[200.0, 3.0], [5000.0, 1.0 / (n + 2)]]),
                            som_weights=rng.standard_normal((10, 50)), som_hits=np.arange(10.0) + n,
                            fsnn_weights=rng.uniform(0, 1, (25, 25)))


def _hubot(*args, data_dir, stdin=subprocess.DEVNULL):
    return subprocess.run([sys.executable, "-m", "hubot.cli", "kb", *args, "--set", f'motion.data_dir="{data_dir}"'],
                          capture_output=True, text=True, timeout=60, stdin=stdin)


def test_export_reset_import_round_trip(tmp_path):
    data = tmp_path / "data"
    _fill(data)
    with KnowledgeBase(data) as kb:
        before = kbtool.snapshot(kb)
    out = tmp_path / "kb.json"
    r = _hubot("export", str(out), data_dir=data)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["format"] == "hubot-knowledge" and doc["version"] == kbtool.VERSION
    assert [n["node"] for n in doc["nodes"]] == [0, 1, 2] and len(doc["trials"]) == 4
    r = _hubot("reset", "--yes", data_dir=data)
    assert r.returncode == 0, r.stderr
    assert not (data / "knowledge.db").exists()
    assert _hubot("list", data_dir=data).returncode == 2
    r = _hubot("import", str(out), data_dir=data)
    assert r.returncode == 0, r.stderr
    with KnowledgeBase(data) as kb:
        after = kbtool.snapshot(kb)
        assert np.allclose(kb.array("som_weights"), np.asarray(before["arrays"]["som_weights"]["data"]).reshape(10, 50))
    for key in ("arrays", "nodes"):
        assert after[key] == before[key]
    # Trial ids are the new file's own; everything else comes back exactly.
    strip = [{k: v for k, v in t.items() if k != "id"} for t in before["trials"]]
    assert [{k: v for k, v in t.items() if k != "id"} for t in after["trials"]] == strip
    listing = _hubot("list", data_dir=data)
    assert listing.returncode == 0 and "4 trials" in listing.stdout
    shown = _hubot("show", "1", data_dir=data)
    assert shown.returncode == 0 and "node 1: arm right" in shown.stdout and len(shown.stdout.splitlines()) == 1 + 10 + 1


def test_import_refuses_a_non_empty_knowledge_base(tmp_path):
    data = tmp_path / "data"
    _fill(data)
    out = tmp_path / "kb.json"
    assert _hubot("export", str(out), data_dir=data).returncode == 0
    r = _hubot("import", str(out), data_dir=data)
    assert r.returncode == 2 and "kb reset" in r.stderr
    with KnowledgeBase(data) as kb:
        assert len(kb.trials()) == 4  # unchanged


@pytest.mark.parametrize("content, says", [
    ('{"type": "FeatureCollection", "features": []}', "not a Hubot knowledge export"),
    ("not json at all", "not JSON"),
    ('{"format": "hubot-knowledge", "version": 99, "arrays": {}, "nodes": [], "trials": []}', "version 99"),
    ('{"format": "hubot-knowledge", "version": 1, "arrays": {}, "nodes": [{"node": 0, "arm": "right", '
     '"fitness": 0.1, "trajectory_rad": [[0, 1]]}], "trials": []}', "nodes[0].trajectory_rad"),
])
def test_a_foreign_or_mismatched_file_gives_one_clear_line(tmp_path, content, says):
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    r = _hubot("import", str(bad), data_dir=tmp_path / "data")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], r.stderr
    assert "Traceback" not in r.stderr


def test_reset_asks_for_confirmation(tmp_path):
    data = tmp_path / "data"
    _fill(data, trials=1)
    r = _hubot("reset", data_dir=data)  # no terminal, no --yes: refused
    assert r.returncode == 2 and "--yes" in r.stderr
    assert (data / "knowledge.db").exists()
    lines: list[str] = []
    assert kbtool.cmd_reset(_cfg(data), yes=False, out=lines.append, ask=lambda _: "n") == 1
    assert (data / "knowledge.db").exists()
    assert kbtool.cmd_reset(_cfg(data), yes=False, out=lines.append, ask=lambda _: "y") == 0
    assert not (data / "knowledge.db").exists()


# -- what import reads -----------------------------------------------------------------------------

def _one_line(r: subprocess.CompletedProcess, says: str) -> None:
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0] and "Traceback" not in r.stderr, r.stderr


def test_import_reads_no_more_than_its_bound(tmp_path):
    data, small = tmp_path / "data", ("--set", "som.knowledge_import_max_mb=1")
    # A device has no size: at most the bound + 1 byte is read (it was read until the kernel killed it).
    _one_line(_hubot("import", "/dev/zero", *small, data_dir=data), "more than som.knowledge_import_max_mb = 1 MB")
    # A file's size is checked before anything is read: a sparse 1 TB file is refused at once.
    huge = tmp_path / "huge.json"
    with open(huge, "wb") as fh:
        fh.truncate(10 ** 12)
    _one_line(_hubot("import", str(huge), data_dir=data), "1000000.0 MB, more than som.knowledge_import_max_mb = 64 MB")
    # A pipe that stays open after bound + 1 bytes: refused then, without waiting for more.
    proc = subprocess.Popen([sys.executable, "-m", "hubot.cli", "kb", "import", "/dev/stdin", *small,
                             "--set", f'motion.data_dir="{data}"'], stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    feeder = threading.Thread(target=_feed, args=(proc.stdin, 1_000_001), daemon=True)
    feeder.start()
    try:
        assert proc.wait(timeout=60) == 2
        assert b"more than som.knowledge_import_max_mb = 1 MB" in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        feeder.join(timeout=10)
        proc.stdin.close()
        proc.stderr.close()
    assert not (data / "knowledge.db").exists()


def _feed(pipe, n: int) -> None:
    try:
        pipe.write(b" " * n)
        pipe.flush()
    except BrokenPipeError:
        pass


def _export(tmp_path) -> dict:
    data = tmp_path / "src"
    _fill(data)
    with KnowledgeBase(data) as kb:
        return kbtool.snapshot(kb)


@pytest.mark.parametrize("where, key", [
    ([], "payload"),
    (["nodes", 0], "comment"),
    (["trials", 1], "x" * 200),
    (["arrays", "som_weights"], "dtype"),
])
def test_import_refuses_an_unknown_key_naming_it(tmp_path, where, key):
    doc = _export(tmp_path)
    obj = doc
    for step in where:
        obj = obj[step]
    obj[key] = "A" * 5_000_000 if not where else 1  # an unknown key was a silent carrier of 50 MB
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    _one_line(_hubot("import", str(bad), data_dir=tmp_path / "data"), f"unknown key {repr(key)[:40]}")
    assert not (tmp_path / "data" / "knowledge.db").exists()


def test_an_export_carries_each_nodes_score(tmp_path):
    data = tmp_path / "data"
    with KnowledgeBase(data) as kb:
        kb.record_trial(node=2, is_new=True, arm="left", trajectory_rad=np.zeros((3, 4)), fitness=0.3,
                        fitness_history=np.array([[1.0, 0.3]]), som_weights=np.zeros((4, 5)), som_hits=np.ones(4),
                        fsnn_weights=np.zeros((25, 25)), score=0.0125)
    out = tmp_path / "kb.json"
    assert _hubot("export", str(out), data_dir=data).returncode == 0
    assert json.loads(out.read_text())["nodes"][0]["score"] == 0.0125
    assert _hubot("import", str(out), data_dir=tmp_path / "copy").returncode == 0
    with KnowledgeBase(tmp_path / "copy") as kb:
        assert kb.node(2).score == 0.0125


# -- reset and import while motion runs ----------------------------------------------------------

def test_reset_and_import_refuse_while_the_motion_process_runs(tmp_path):
    from common.keys import KeySpace
    from common.zenoh_session import get_one, open_session
    from helpers import Proc, free_port, wait_for

    data = tmp_path / "data"
    export = tmp_path / "kb.json"
    _fill(tmp_path / "src")
    assert _hubot("export", str(export), data_dir=tmp_path / "src").returncode == 0
    def flags(port: int) -> list[str]:  # a motion process of its own (entry, in-process CAN bus) on this data_dir
        return ["--connect", f"tcp/127.0.0.1:{port}", "--can-interface", "virtual", "--can-channel",
                f"kb-{free_port()}", "--set", f'motion.data_dir="{data}"']
    port = free_port()
    motion = Proc("motion", ["-m", "motion_cpu.main", *flags(port)])
    try:
        motion.wait_line("hubot-motion: up", 60)
        cfg = load_config(overrides=[f'zenoh.entry="tcp/127.0.0.1:{port}"'], environ={})
        with contextlib.closing(open_session(cfg.zenoh)) as session:
            state = wait_for(lambda: get_one(session, KeySpace(cfg.zenoh.prefix).motion_state, timeout_s=2.0), 30,
                             "the motion state")
        assert json.loads(state)["learning"]["lost_trials"] == 0
        for args in (("reset", "--yes"), ("import", str(export))):
            r = _hubot(*args, data_dir=data)
            _one_line(r, f"in use by the motion process, pid {motion.proc.pid} (python -m motion_cpu.main)")
            assert "systemctl stop hubot-motion" in r.stderr and "Ctrl-C on `hubot up`" in r.stderr
        assert (data / "knowledge.db").exists() and motion.proc.poll() is None
        # A second motion process on the same knowledge base is refused as well.
        second = subprocess.run([sys.executable, "-m", "motion_cpu.main", *flags(free_port())], capture_output=True,
                                text=True, timeout=60)
        assert second.returncode == 2 and "Traceback" not in second.stderr
        errors = [line for line in second.stderr.splitlines() if line.startswith("error:")]
        assert len(errors) == 1 and f"held by pid {motion.proc.pid}" in errors[0], second.stderr
        assert motion.interrupt() == 0
    finally:
        motion.ensure_dead()
    assert _hubot("reset", "--yes", data_dir=data).returncode == 0
    assert _hubot("import", str(export), data_dir=data).returncode == 0


def test_a_reset_refused_under_a_holder_loses_none_of_its_trials_and_kill_9_frees_it(tmp_path):
    # A real second process holding the knowledge base open the way motion does (lock and all):
    # before the lock, reset deleted the file under it and its later trials went nowhere.
    writer = Path(__file__).resolve().parents[1] / "learning" / "kb_writer.py"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    data = tmp_path / "data"
    holder = subprocess.Popen([sys.executable, str(writer), str(data), "2", "hold"], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert [holder.stdout.readline().strip() for _ in range(3)] == ["committed 1", "committed 2", "holding"]
        _one_line(_hubot("reset", "--yes", data_dir=data), f"pid {holder.pid}")
        holder.stdin.write("go\n")
        holder.stdin.flush()
        assert holder.stdout.readline().strip() == "committed 3"
        holder.kill()
        assert holder.wait(timeout=30) == -signal.SIGKILL
    finally:
        if holder.poll() is None:
            holder.kill()
            holder.wait()
        holder.stdin.close()
        holder.stdout.close()
    with KnowledgeBase(data) as kb:
        assert [t.id for t in kb.trials()] == [1, 2, 3]
    assert _hubot("reset", "--yes", data_dir=data).returncode == 0  # the kernel dropped the lock
