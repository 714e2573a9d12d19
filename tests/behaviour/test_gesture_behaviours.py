"""Interaction and imitation with the real learner and knowledge base, no processes: a novel gesture
is offered to imitation, a trial plays on the imitation arm, a known gesture is answered on both arms."""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from common.config import Config
from common.messages import HandSample
from common.modes import BehaviourName
from motion_cpu.actuation.arbiter import Arbiter, Channel
from motion_cpu.actuation.player import Clip, Player
from motion_cpu.behaviour.base import BehaviourContext
from motion_cpu.behaviour.gestures import GestureWorker
from motion_cpu.behaviour.imitation import ImitationBehaviour
from motion_cpu.behaviour.interaction import InteractionBehaviour
from motion_cpu.behaviour.reproduction import ReproductionPolicy
from motion_cpu.behaviour.segmentation import Gesture, GestureSegmenter
from motion_cpu.learning.knowledge_base import KnowledgeBase
from motion_cpu.learning.learner import ImitationLearner
from evaluation.synthetic_gestures import gesture_dataset

DURATION_S = 0.8


class StillHead:
    """A head servo stand-in: the person is always in view, the head looks ahead."""

    def update(self, obs, now_s): pass
    def request(self, now_s): return {"head_pan": 0.0, "head_tilt": 0.0}
    def lost_for_s(self, now_s): return 0.0
    def summary(self): return {}


def gesture(name: str, seed: int, duration_s: float = DURATION_S) -> Gesture:
    paths, _ = gesture_dataset(repetitions=1, seed=seed, names=(name,))
    path = paths[0]
    return Gesture(path_uv=path, timestamps_s=np.linspace(0.0, duration_s, len(path)), first_frame=0,
                   last_frame=len(path) - 1)


@pytest.fixture
def rig(tmp_path):
    cfg = Config()
    cfg.ssga2.evaluations = 1000
    events: list[tuple[str, dict]] = []
    got = threading.Condition()

    def emit(kind, **detail):
        with got:
            events.append((kind, detail))
            got.notify_all()
    arbiter = Arbiter()
    measured = {}
    ctx = BehaviourContext(arbiter, lambda: dict(measured), emit, time.monotonic)
    kb = KnowledgeBase(tmp_path, "kb.db")
    learner = ImitationLearner(cfg, kb, (160, 120))
    player = Player(arbiter, ctx.measured)
    worker = GestureWorker(learner, GestureSegmenter(cfg.segmentation), player, emit)
    policy = ReproductionPolicy("different_phase", 0.5, 0, lambda node: [])
    interaction = InteractionBehaviour(ctx, worker, StillHead(), policy, cfg.behaviour)
    imitation = ImitationBehaviour(ctx, worker, StillHead(), "right", cfg.behaviour)

    def wait_event(kind: str, timeout_s: float = 20.0) -> dict:
        deadline = time.monotonic() + timeout_s
        with got:
            while True:
                for k, d in events:
                    if k == kind:
                        return d
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"no {kind!r} event within {timeout_s} s; got {[k for k, _ in events]}")
                got.wait(left)
    yield ctx, interaction, imitation, events, wait_event, arbiter
    worker.close()
    kb.close()


def poll_suggestion(behaviour, timeout_s: float = 20.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        s = behaviour.tick(time.monotonic())
        if s is not None:
            return s
        time.sleep(0.02)
    raise AssertionError("no suggestion")


def test_novel_gesture_goes_to_imitation_which_learns_plays_and_hands_back(rig):
    ctx, interaction, imitation, events, wait_event, arbiter = rig
    g = gesture("circle_cw", 0)
    interaction.enter(time.monotonic())
    interaction.worker.submit(g, "answer", interaction._answer)
    s = poll_suggestion(interaction)
    assert s.behaviour is BehaviourName.IMITATION and s.payload is g
    interaction.exit(time.monotonic())
    imitation.enter(time.monotonic(), s.payload)
    trial = wait_event("trial")
    assert trial["new"] is True
    # The arm plays the plan: the imitation owns the right arm while it plays.
    deadline = time.monotonic() + 10
    while arbiter.owner(Channel.RIGHT_ARM) != "imitation" and time.monotonic() < deadline:
        time.sleep(0.01)
    assert arbiter.owner(Channel.RIGHT_ARM) == "imitation"
    assert wait_event("reproduced")["node"] == trial["node"]
    s = poll_suggestion(imitation)
    assert s.behaviour is BehaviourName.INTERACTION
    imitation.tick(time.monotonic() + 5)
    assert arbiter.owner(Channel.RIGHT_ARM) is None  # freed once played


def _learn_square(imitation, wait_event, duration_s: float = DURATION_S) -> dict:
    """One imitation trial on a square, so that the next square is known: its ``reproduced`` event."""
    imitation.enter(time.monotonic())
    imitation.worker.submit(gesture("square", 1, duration_s), "trial", imitation._trial)
    played = wait_event("reproduced")
    imitation.exit(time.monotonic())
    return played


def test_known_gesture_is_answered_on_both_arms_with_the_phase_offset(rig):
    ctx, interaction, imitation, events, wait_event, arbiter = rig
    _learn_square(imitation, wait_event)
    interaction.enter(time.monotonic())
    interaction.worker.submit(gesture("square", 2), "answer", interaction._answer)
    answering = wait_event("answering")
    assert sorted(answering["arms"]) == ["left", "right"]
    assert answering["answer"] == "different_phase"
    assert answering["delays_s"][1] == pytest.approx(0.5 * answering["duration_s"], abs=1e-3)
    assert arbiter.owner(Channel.LEFT_ARM) == "interaction" and arbiter.owner(Channel.RIGHT_ARM) == "interaction"
    wait_event("answered")


def test_an_answer_is_played_at_the_tempo_of_the_gesture_it_answers(rig):
    # Learned from a square drawn in 1.6 s, answered to one drawn in 2.4 s: the answer takes 0.8 s
    # longer than the trial did (both slow enough for the limits, so neither is slowed down).
    ctx, interaction, imitation, events, wait_event, arbiter = rig
    trial = _learn_square(imitation, wait_event, duration_s=1.6)
    interaction.enter(time.monotonic())
    interaction.worker.submit(gesture("square", 2, duration_s=2.4), "answer", interaction._answer)
    answering = wait_event("answering")
    assert trial["slowdown"] == 1.0 and answering["slowdown"] == 1.0
    assert answering["duration_s"] - trial["duration_s"] == pytest.approx(0.8, abs=0.03)
    wait_event("answered")


def _hand_stream(path: np.ndarray, rate_hz: float = 30.0, rest_s: float = 1.0) -> list[HandSample]:
    """A gesture as sensing sends it: at rest, the path, at rest again."""
    uv = [path[0]] * int(rest_s * rate_hz) + list(path) + [path[-1]] * int(rest_s * rate_hz)
    return [HandSample(frame=k, stamp=k / rate_hz, found=True, u=float(u), v=float(v)) for k, (u, v) in enumerate(uv)]


def test_a_known_gesture_is_recognised_while_the_hand_rests_and_answered_without_recognising_again(rig):
    ctx, interaction, imitation, events, wait_event, arbiter = rig
    _learn_square(imitation, wait_event)
    learner = interaction.worker.learner
    calls = []
    real_answer = learner.answer
    learner.answer = lambda g: calls.append(g) or real_answer(g)
    interaction.enter(time.monotonic())
    for sample in _hand_stream(gesture("square", 2).path_uv):
        interaction.on_hand(sample)
        deadline = time.monotonic() + 5.0  # the worker takes up what was queued (a look-ahead runs before a job)
        while not interaction.worker._queue.empty() and time.monotonic() < deadline:
            time.sleep(0.001)
    answering = wait_event("answering")
    assert answering["latency_ms"]["recognised_ahead"] is True
    assert len(calls) == 1 and interaction.recognised_ahead == 1
    # The look-ahead saw exactly the gesture the segmenter then ended.
    gestures = [d for k, d in events if k == "gesture" and d["behaviour"] == "answer"]
    assert len(gestures) == 1 and gestures[0]["samples"] == len(calls[0].path_uv)
    wait_event("answered")


def test_exit_stops_what_plays_and_frees_the_arms(rig):
    ctx, interaction, imitation, events, wait_event, arbiter = rig
    imitation.enter(time.monotonic())
    imitation.worker.submit(gesture("wave", 3), "trial", imitation._trial)
    wait_event("trial")
    deadline = time.monotonic() + 10
    while arbiter.owner(Channel.RIGHT_ARM) != "imitation" and time.monotonic() < deadline:
        time.sleep(0.01)
    imitation.exit(time.monotonic())
    assert all(owner is None for owner in arbiter.owners().values())
    time.sleep(0.3)
    assert "reproduced" not in [k for k, _ in events]


def test_clip_plays_its_timed_configurations_and_mirrors_onto_the_other_arm():
    traj = np.array([[0.2, 0.3, 0.1, 0.5], [0.8, 0.6, -0.2, 1.0], [0.4, 0.2, 0.3, 0.7]])
    linear = Clip("right", traj, np.array([0.0, 0.2, 1.0]), smoothing_s=0.0)
    assert np.allclose(linear.at(0.2), traj[1]) and np.allclose(linear.at(0.6), (traj[1] + traj[2]) / 2)
    assert np.allclose(linear.at(5.0), traj[2])
    clip = Clip("right", traj, np.array([0.0, 0.2, 1.0]))  # smoothed: the same motion, its corners rounded
    assert clip.duration_s == pytest.approx(1.0 + 2 * clip.lead_s) and clip.lead_s == pytest.approx(clip.smoothing_s / 2, abs=0.006)
    assert np.array_equal(clip.at(0.0), traj[0]) and np.array_equal(clip.at(clip.duration_s), traj[2])
    lead = clip.lead_s
    assert np.allclose(clip.at(lead + 0.6), (traj[1] + traj[2]) / 2, atol=1e-6)  # mid-segment: as it was
    assert np.abs(clip.at(lead + 0.2) - traj[1]).max() < 0.1  # the corner: rounded, not cut
    # A velocity step (at most twice the fastest segment's speed) is spread over a box of about lead_s.
    fastest = np.abs(np.diff(traj, axis=0) / np.diff([0.0, 0.2, 1.0])[:, None]).max()
    v = np.diff(clip.table, axis=0) / 0.005
    assert np.abs(np.diff(v, axis=0)).max() / 0.005 <= 2 * fastest / clip.lead_s
    other = clip.on_other_arm()
    assert other.arm == "left" and np.allclose(other.on_other_arm().trajectory_rad, traj)
    with pytest.raises(ValueError):
        Clip("right", traj, np.array([0.0, 0.5, 0.5]))
