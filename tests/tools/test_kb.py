"""``hubot kb``: export -> reset -> import gives back the same knowledge; bad files give one clear line."""
from __future__ import annotations

import json
import subprocess
import sys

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
