"""The demo's observer and live view without processes: the sim's gesture name joins the robot's gestures
by frame, events become sentences, and plain output never dumps raw events."""
from __future__ import annotations

import io

from rich.console import Console

from common.config import load_config
from common.messages import Event, MotionState, SimTruth
from helpers import free_port
from hubot.demo import story_complete
from hubot.live_view import LiveView, render, status_line
from hubot.observer import Observer


def _observer(lines: list[str]) -> Observer:
    cfg = load_config(overrides=[f'zenoh.entry="tcp/127.0.0.1:{free_port()}"'], environ={})
    return Observer(cfg, on_line=lines.append, known_nodes={4})


def _truth(frame: int, name: str | None) -> SimTruth:
    return SimTruth(stamp=0.0, sim_time_s=frame / 30, end_effectors={"right": [0.2, -0.2, 0.6]}, frame=frame,
                    glove={"u": 80.0, "v": 60.0, "visible": True},
                    gesture={"name": name, "phase": 0.5} if name else None)


def test_events_become_sentences_named_by_the_sims_truth():
    lines: list[str] = []
    obs = _observer(lines)
    try:
        for f in range(100, 130):
            obs._on_truth(_truth(f, "circle_cw" if f < 126 else "wave"))
        obs._on_state(MotionState(mode="auto", behaviour="interaction", estop=False))
        obs._on_event(Event("gesture", {"behaviour": "imitation", "frames": [100, 129], "duration_s": 1.0}))
        obs._on_event(Event("trial", {"trial": 1, "node": 3, "new": True, "fitness": 0.19, "mean_error_mm": 0.1,
                                      "evaluations": 5000, "plan_ms": 80.0, "quantisation_error": 1.2}))
        v = obs.snapshot()
        assert v.learned == {"circle_cw": [3]} and v.recognition["status"] == "new"
        assert not story_complete(v, ["circle_cw"], "imitation")  # learned, not yet played
        obs._on_event(Event("reproduced", {"trial": 1, "node": 3}))
        obs._on_event(Event("gesture", {"behaviour": "interaction", "frames": [100, 129], "duration_s": 1.0}))
        obs._on_event(Event("recognised", {"node": 4, "quantisation_error": 0.2, "arm": "right",
                                           "answer": "same_phase"}))
        obs._on_event(Event("answering", {"node": 4, "answer": "same_phase", "arms": ["right", "left"]}))
        assert obs.snapshot().planning == "answering on the right and left arms (same phase)"
        obs._on_event(Event("trial", {"trial": 2, "node": 4, "new": False}))
        v = obs.snapshot()
    finally:
        obs.close()
    assert story_complete(v, ["circle_cw"], "imitation") and not story_complete(v, ["circle_cw"], "auto")
    assert v.recognition == {"node": 4, "status": "known from an earlier session", "gesture": "circle_cw",
                             "quantisation_error": None}
    assert any("circle_cw -> SOM node 3 (new)" in ln for ln in lines), lines
    assert any("reproduced circle_cw" in ln for ln in lines)
    assert any("recognised circle_cw as node 4; it answers (same phase)" in ln for ln in lines), lines
    assert v.mode == "auto" and v.truth_gesture == "wave"


def test_plain_output_is_sentences_and_a_status_line():
    lines: list[str] = []
    obs = _observer(lines)
    out = io.StringIO()
    try:
        obs._on_event(Event("behaviour_changed", {"behaviour": "search", "reason": "nobody in view"}))
        with LiveView(obs.snapshot, stream=out) as view:  # a StringIO is not a terminal: plain lines
            for ln in lines:
                view.line(ln)
            view.tick()
        panel = Console(file=io.StringIO(), width=120, record=True)
        panel.print(render(obs.snapshot(), "hubot demo"))
        text = panel.export_text()
    finally:
        obs.close()
    printed = out.getvalue().splitlines()
    assert printed[0].endswith("behaviour -> search (nobody in view)")
    assert len(printed) == 2 and printed[1].startswith("hubot demo: [") and "behaviour search" in printed[1]
    assert "learned none" in status_line(obs.snapshot())
    assert "person draws (sim's truth)" in text and "robot recognises" in text and "frame rate" in text
    assert not any("detail=" in ln or "node=" in ln for ln in printed)
