"""The report's trial-loop figure: imitation's trial and the background refinements of answered gestures,
per node and repetition; a refinement's trial event is no gesture's result."""
from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("matplotlib")
from hubot.report.figures import fig_loop, loop_rows  # noqa: E402
from hubot.report.session import Session, episodes  # noqa: E402

S = 1_000_000_000


def _session() -> Session:
    """A circle learned (trial 1), then answered twice and refined after each answer; the second refinement's
    event arrives after the next gesture was cut."""
    trial = {"node": 0, "new": False, "fitness": 0.004, "evaluations": 1300, "warm_start": True}
    events = [(1.0, "gesture", {"frames": [0, 60], "duration_s": 2.0, "behaviour": "trial"}),
              (1.2, "trial", {**trial, "trial": 1, "new": True, "source": "imitation", "score": 4e-4,
                              "best_score": 4e-4, "warm_start": False}),
              (4.0, "reproduced", {"trial": 1, "node": 0, "duration_s": 2.0}),
              (6.0, "gesture", {"frames": [100, 160], "duration_s": 2.0, "behaviour": "answer"}),
              (6.1, "recognised", {"node": 0, "answer": "same_phase"}),
              (6.1, "answering", {"node": 0, "arms": ["right", "left"], "delays_s": [0, 0], "duration_s": 2.0}),
              (8.5, "answered", {"node": 0}),
              (8.6, "trial", {**trial, "trial": 2, "source": "refine", "frames": [100, 160], "score": 3e-4,
                              "best_score": 3e-4}),
              (9.0, "gesture", {"frames": [200, 260], "duration_s": 2.0, "behaviour": "answer"}),
              (9.1, "trial", {**trial, "trial": 3, "source": "refine", "frames": [200, 260], "score": 5e-4,
                              "best_score": 3e-4}),
              (9.2, "recognised", {"node": 0, "answer": "other_arm"})]
    s = Session(Path("x.mcap"), "hubot")
    s.events = [(int(t * S), kind, d) for t, kind, d in events]
    s.truth = [(int(f * S / 30), {"frame": f, "gesture": {"name": "circle_cw"}}) for f in range(0, 300)]
    s.episodes = episodes(s)
    return s


def test_a_refinement_is_no_gesture_s_result_and_each_trial_is_a_repetition_of_its_node(tmp_path):
    s = _session()
    assert [e.result for e in s.episodes] == ["trial", "recognised", "recognised"]
    rows = loop_rows(s.trial_events())
    assert [(r["node"], r["repetition"], r["source"], r["gesture"]) for r in rows] == [
        (0, 1, "imitation", "circle_cw"), (0, 2, "refine", "circle_cw"), (0, 3, "refine", "circle_cw")]
    assert [r["best_score"] for r in rows] == [4e-4, 3e-4, 3e-4]  # the knowledge base kept the better
    out = tmp_path / "fig_loop.png"
    assert fig_loop(s.trial_events(), out) == "fig_loop.png" and out.stat().st_size > 1000


def test_a_new_gesture_on_a_node_starts_its_repetitions_again_and_an_empty_session_still_draws(tmp_path):
    trials = [(0, {"node": 2, "new": True, "score": 1e-4}, "wave"), (1, {"node": 2, "source": "refine"}, "wave"),
              (2, {"node": 2, "new": True, "score": 2e-4}, "square")]
    assert [r["repetition"] for r in loop_rows(trials)] == [1, 2, 1]
    assert fig_loop([], tmp_path / "empty.png") == "empty.png"
