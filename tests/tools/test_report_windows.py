"""The report's robot path is the played gesture itself: not the approach to its start, not the return."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")
from hubot.report.figures import robot_path  # noqa: E402
from hubot.report.session import HOLD_END_S, Session, episodes  # noqa: E402

S = 1_000_000_000


def _session(events: list[tuple[float, str, dict]], hand_at) -> Session:
    """Truth at 100 Hz over 10 s: the right hand at ``hand_at(t)``, the left at rest."""
    s = Session(Path("x.mcap"), "hubot")
    s.events = [(int(t * S), kind, d) for t, kind, d in events]
    s.truth = [(int(t * S), {"sim_time_s": t, "end_effectors": {"right": hand_at(t), "left": [0.0, 0.2, 0.2]}})
               for t in np.arange(0.0, 10.0, 0.01)]
    s.episodes = episodes(s)
    return s


def test_an_answer_s_path_starts_after_its_approach_and_lasts_its_played_duration():
    # Gesture 2 s long; the answer starts at t=3 with a 1 s approach, then plays 2.4 s (slowed), then returns.
    events = [(2.9, "gesture", {"frames": [0, 60], "duration_s": 2.0, "behaviour": "answer"}),
              (3.0, "recognised", {"node": 0}),
              (3.0, "answering", {"node": 0, "arms": ["right"], "delays_s": [0.0], "duration_s": 2.4, "approach_s": 1.0}),
              (6.7, "answered", {"node": 0})]
    s = _session(events, lambda t: [0.0, -0.2, 0.5 if 4.0 <= t <= 6.4 else 0.2])
    arm, xyz, times, _ = robot_path(s, s.episodes[0])
    assert arm == "right"
    assert times[0] == pytest.approx(4.0, abs=0.02) and times[-1] == pytest.approx(6.4, abs=0.02)
    assert np.all(xyz[:, 2] == 0.5)  # nothing of the approach or the return


def test_a_trial_s_path_ends_where_the_player_held_its_last_configuration():
    played_s, end = 2.0, 7.0 + HOLD_END_S
    events = [(1.0, "gesture", {"frames": [0, 60], "duration_s": 2.0, "behaviour": "trial"}),
              (1.2, "trial", {"node": 0, "new": True}),
              (end, "reproduced", {"node": 0, "duration_s": played_s})]
    s = _session(events, lambda t: [0.0, -0.2, 0.5 if 5.0 <= t <= 7.0 else 0.2])
    _, xyz, times, _ = robot_path(s, s.episodes[0])
    assert times[0] == pytest.approx(5.0, abs=0.02) and times[-1] == pytest.approx(7.0, abs=0.02)
    assert np.all(xyz[:, 2] == 0.5)


def test_an_answer_played_on_the_other_arm_is_mirrored_back_before_it_is_compared():
    """A motion learnt on the right arm and played on the left is its mirror image: y is flipped back."""
    from hubot.report.figures import compared_path
    events = [(2.9, "gesture", {"frames": [0, 60], "duration_s": 2.0, "behaviour": "answer"}),
              (3.0, "recognised", {"node": 0, "arm": "right", "answer": "other_arm"}),
              (3.0, "answering", {"node": 0, "arms": ["left"], "delays_s": [0.0], "duration_s": 2.0, "approach_s": 0.5}),
              (6.0, "answered", {"node": 0})]
    s = Session(Path("x.mcap"), "hubot")
    s.events = [(int(t * S), kind, d) for t, kind, d in events]
    # The left hand moves along +y while the right rests.
    s.truth = [(int(t * S), {"sim_time_s": t, "end_effectors": {"right": [0.0, -0.2, 0.2],
                                                                "left": [0.0, 0.2 + 0.05 * t, 0.3]}})
               for t in np.arange(0.0, 10.0, 0.01)]
    s.episodes = episodes(s)
    arm, xyz, _, label = compared_path(s, s.episodes[0])
    assert arm == "right" and "left hand, mirrored back" in label
    assert np.all(xyz[:, 1] < 0) and np.all(np.diff(xyz[:, 1]) < 0)  # mirrored: -y, moving to -y
