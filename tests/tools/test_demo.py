"""``hubot demo`` end to end: it ends by itself with a report whose numbers are the recording's, and a
second run recognises what the first one learned."""
from __future__ import annotations

import re

import pytest

from hubot import mcap_io
from demo_runs import GESTURES

pytestmark = pytest.mark.slow


def _recorded_events(path, kind: str) -> list[dict]:
    return [m.json()["detail"] for m in mcap_io.read(path)
            if m.topic.endswith("/motion/events") and m.json().get("type") == kind]


def test_demo_ends_by_itself_with_a_report(first_demo):
    out = first_demo.output
    assert "ending: story complete" in out, out[-3000:]
    index = re.search(r"report: (\S+index\.html)", out).group(1)
    assert index == str(first_demo.report / "index.html")
    # Plain output speaks sentences, not raw event dumps.
    assert not re.search(r"\btrial trial=|\bnode=\d|quantisation_error=", out), out
    s = first_demo.summary
    recorded = _recorded_events(first_demo.recording, "trial")
    # A known gesture answered in interaction is refined in the background: its trial is no gesture's result.
    trials = [t for t in recorded if t.get("source") != "refine"]
    assert [(r["node"], r["fitness"], r["plan_ms"]) for r in s["trials"] if r["result"] == "trial"] == \
        [(t["node"], t["fitness"], t["plan_ms"]) for t in trials]
    assert s["timings"]["trials"] == len(trials) >= len(GESTURES)
    assert s["timings"]["refinements"] == len(recorded) - len(trials)
    assert {r["gesture"] for r in s["recognition"]} >= set(GESTURES)
    ids = [f["id"] for f in s["figures"]]
    assert {"fig3", "fig4", "fig7", "fig8", "fig11"} <= set(ids)
    assert sum(i.startswith("fig9_") for i in ids) >= len(GESTURES)
    for f in s["figures"]:
        assert (first_demo.report / f["file"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert s["video"]["file"] and (first_demo.report / s["video"]["file"]).stat().st_size > 10_000
    # Figs. 9-10 through the real stack: the robot's hand (sim truth) draws the person's gesture.
    reproduced = [f for f in s["fidelity"] if f["result"] == "trial"]
    assert {f["gesture"] for f in reproduced} >= set(GESTURES), s["fidelity"]
    for f in reproduced:
        assert f["disparity"] <= 0.1 and f["direction_kept"], f


def test_a_second_run_recognises_what_the_first_learned(first_demo, second_demo):
    learned: dict[str, set[int]] = {}
    for r in first_demo.summary["trials"]:
        if r["result"] == "trial":
            learned.setdefault(r["gesture"], set()).add(r["node"])
    s = second_demo.summary
    assert set(s["known_before"]) == set().union(*learned.values())
    rows = {r["gesture"]: r for r in s["recognition"]}
    answered = {g: {int(n) for n in r["answered_nodes"].split()} for g, r in rows.items() if r["answered_nodes"] != "-"}
    # At least one gesture is answered from the first run's knowledge, and every answer is that gesture's node.
    assert answered, rows
    for g, nodes in answered.items():
        assert nodes <= learned.get(g, set()), (g, nodes, learned)
        assert rows[g]["known_from_earlier_run"] == "yes", rows
