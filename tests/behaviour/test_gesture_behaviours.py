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
from motion_cpu.actuation.player import Player
from motion_cpu.behaviour.base import BehaviourContext
from motion_cpu.behaviour.gestures import GestureWorker
from motion_cpu.behaviour.imitation import ImitationBehaviour
from motion_cpu.behaviour.interaction import InteractionBehaviour
from motion_cpu.behaviour.reproduction import ReproductionPolicy
from motion_cpu.learning.knowledge_base import KnowledgeBase
from motion_cpu.learning.learner import ImitationLearner
from motion_cpu.learning.segmentation import Gesture, GestureSegmenter
from motion_cpu.planning.clip import Clip
from evaluation.synthetic_gestures import gesture_dataset
from helpers import wait_for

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
    # Learned from a square drawn in 2.4 s, answered to one drawn in 3.2 s: the answer takes 0.8 s
    # longer than the trial did (the trial's size fitted to its tempo, the answer slower still).
    ctx, interaction, imitation, events, wait_event, arbiter = rig
    # The trial's size fitted to its tempo alone: no size floor (by default a square is drawn 21 cm
    # across and gives way in time at 2.4 s: tests/learning/test_placement.py).
    imitation.worker.learner.cfg.ssga2.min_size_cm = 0.0
    trial = _learn_square(imitation, wait_event, duration_s=2.4)
    interaction.enter(time.monotonic())
    interaction.worker.submit(gesture("square", 2, duration_s=3.2), "answer", interaction._answer)
    answering = wait_event("answering")
    # Neither falls behind the person's clock by more than the tolerance (the trial's size was fitted).
    assert answering["gave_up"] == "nothing" and answering["lateness"] <= 0.07, (trial, answering)
    # The answer plays for the gesture's 3.2 s, late by at most the tolerance, plus the smoothing's lead:
    # 0.8 s longer than the trial played, not at the tempo the motion was learned at.
    assert 3.2 <= answering["duration_s"] <= 3.2 * 1.07 + 0.15
    assert abs(answering["duration_s"] - trial["duration_s"] - 0.8) <= 0.07 * 3.2 + 0.15, (trial, answering)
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


def _later(g: Gesture, frames: int) -> Gesture:
    """The same gesture cut ``frames`` later in the stream (its events name other frames)."""
    return Gesture(path_uv=g.path_uv, timestamps_s=g.timestamps_s + frames / 30.0,
                   first_frame=g.first_frame + frames, last_frame=g.last_frame + frames)


def _tick_until_suggested(behaviour, timeout_s: float = 60.0):
    """Tick as the coordinator does, the person in view, until the behaviour suggests what runs next."""
    def suggested():
        now = time.monotonic()
        behaviour.presence.reset(now)  # the person stands there and draws
        return behaviour.tick(now)
    return wait_for(suggested, timeout_s, f"a suggestion from {behaviour.name.value}", step_s=0.02)


def _accounted(events, frames) -> list[str]:
    """What became of the gesture cut at ``frames``: reproduced, answered or skipped (with its reason)."""
    out, job_running = [], False
    for kind, d in events:
        if kind == "gesture":
            job_running = d["frames"] == frames
        elif job_running and kind in ("reproduced", "answered"):
            out.append(kind)
        elif kind == "gesture_skipped" and d["frames"] == frames:
            out.append(f"skipped: {d['reason']}")
    return out


def test_a_gesture_cut_while_a_trial_runs_is_reproduced_after_it_not_learned_silently(rig):
    # Under auto the coordinator follows imitation's hand-back at once. A gesture the person drew
    # while the first trial played waits for the worker; it must be reproduced after that trial
    # (or skipped with a reason), never learned with its reproduction dropped by the hand-back.
    ctx, interaction, imitation, events, wait_event, arbiter = rig
    first, second = gesture("square", 1), _later(gesture("circle_cw", 0), 1000)
    imitation.enter(time.monotonic(), first)
    wait_event("trial")  # the first trial is committed and plays now
    imitation.worker.submit(second, "trial", imitation._trial)  # what on_hand does when the segmenter cuts one
    s = _tick_until_suggested(imitation)
    assert s.behaviour is BehaviourName.INTERACTION
    imitation.exit(time.monotonic())
    interaction.enter(time.monotonic())
    fate = wait_for(lambda: _accounted(events, [second.first_frame, second.last_frame]), 30.0,
                    "the second gesture reproduced or skipped with a reason")
    assert fate == ["reproduced"], fate
    trials = [d["trial"] for k, d in events if k == "trial"]
    reproduced = [d["trial"] for k, d in events if k == "reproduced"]
    assert len(trials) == 2 and reproduced == trials  # each learned gesture was played, in order


def test_a_gesture_waiting_when_its_behaviour_ends_is_skipped_with_the_reason(rig):
    ctx, interaction, imitation, events, wait_event, arbiter = rig
    waiting = _later(gesture("wave", 3), 500)
    imitation.enter(time.monotonic())
    imitation.worker.submit(gesture("square", 1), "trial", imitation._trial)
    trial = wait_event("trial")
    imitation.worker.submit(waiting, "trial", imitation._trial)
    imitation.exit(time.monotonic())  # the person walked away: search takes over
    skipped = [d for k, d in events if k == "gesture_skipped"]
    assert any(d["frames"] == [waiting.first_frame, waiting.last_frame] and "ended" in d["reason"] for d in skipped), skipped
    # The first trial was learned but its reproduction did not finish: that is said too, with the trial.
    said = wait_for(lambda: [d for k, d in events if k == "gesture_skipped" and d.get("trial") == trial["trial"]],
                    10.0, "a gesture_skipped event for the trial whose reproduction the exit stopped")
    assert "reproduc" in said[0]["reason"] and "reproduced" not in [k for k, _ in events]


# --- the trial loop in interaction: a known gesture is answered, then refined in the background -------------


class BlockingPlans:
    """Stands in for the worker's ``plan_elsewhere``: records each call's thread and eq. 6's start (the node's
    best trajectory handed to the planner); once ``hold()`` is called, the next call waits for ``release()``
    (so a test can see what happens while a refinement plans), then plans in the planning process."""

    def __init__(self, plan_elsewhere) -> None:
        self._plan = plan_elsewhere
        self.calls: list[dict] = []
        self._held = threading.Event()
        self._go = threading.Event()
        self.blocked = threading.Event()

    def hold(self) -> None:
        self._held.set()

    def release(self) -> None:
        self._go.set()

    def __call__(self, fn, *args):
        self.calls.append({"thread": threading.current_thread().name, "best_rad": args[5]})
        if self._held.is_set() and not self.blocked.is_set():
            self.blocked.set()
            assert self._go.wait(30.0), "the test never released the refinement"
        return self._plan(fn, *args)


def _nth(events, kind: str, n: int = 1, **match) -> list[dict]:
    got = [d for k, d in events if k == kind and all(d.get(f) == v for f, v in match.items())]
    return got if len(got) >= n else []


def test_a_known_gesture_is_answered_then_refined_from_its_node_s_best_and_the_answer_never_waits(rig, monkeypatch):
    ctx, interaction, imitation, events, wait_event, arbiter = rig
    learner = interaction.worker.learner
    learned = _learn_square(imitation, wait_event)
    node = learned["node"]
    best = learner.kb.node(node)
    hits = int(learner.som.hits[node])
    assert len(learner.kb.trials()) == 1
    worker = interaction.worker
    plans = BlockingPlans(worker.plan_elsewhere)
    monkeypatch.setattr(worker, "plan_elsewhere", plans)
    plans.hold()
    interaction.enter(time.monotonic())
    interaction.worker.submit(gesture("square", 2), "answer", interaction._answer)
    wait_for(plans.blocked.is_set, 30.0, "the refinement planning in the background")
    # The answer came first: recognised, its arms claimed, played; the refinement plans after it, off the worker.
    kinds = [k for k, _ in events]
    assert kinds.index("answering") < kinds.index("answered")
    assert plans.calls[0]["thread"] == "gestures-background"
    # eq. 6: the refinement's initial population is centred on the node's best trajectory so far.
    assert plans.calls[0]["best_rad"] is not None and np.array_equal(plans.calls[0]["best_rad"], best.trajectory_rad)
    # While that refinement still plans, the next known gesture is answered at once.
    interaction.worker.submit(_later(gesture("square", 3), 500), "answer", interaction._answer)
    wait_for(lambda: _nth(events, "answering", 2), 30.0, "the second answer while the refinement plans")
    assert not _nth(events, "trial", source="refine")  # nothing committed yet: the answer did not wait for it
    plans.release()
    refined = wait_for(lambda: _nth(events, "trial", 2, source="refine"), 60.0, "both refinements committed")
    first = refined[0]
    assert first["node"] == node and first["answered_node"] == node and not first["new"]
    assert first["warm_start"] is True
    assert first["best_score"] <= min(first["score"], best.score) + 1e-12  # the KB kept the better of old and new
    assert len(learner.kb.trials()) == 3 and learner.som.hits[node] == hits + 2  # the node was refined twice
    kinds = [k for k, _ in events]
    assert kinds.index("answered") < kinds.index("trial", kinds.index("reproduced") + 1)
    assert interaction.summary()["refined"] == 2 and imitation.summary()["refinements"] == 2
    assert worker.planning.calls == 2 and worker.planned_in_thread == 0  # planned in the planning process


def test_with_refine_known_off_a_known_gesture_is_answered_and_not_learned(rig):
    ctx, interaction, imitation, events, wait_event, arbiter = rig
    learner = interaction.worker.learner
    _learn_square(imitation, wait_event)
    interaction.cfg.refine_known = False
    interaction.enter(time.monotonic())
    interaction.worker.submit(gesture("square", 2), "answer", interaction._answer)
    wait_event("answered")
    wait_for(lambda: not interaction.worker.busy, 10.0, "the worker done with the answer")
    assert not interaction.worker.background_waiting()
    assert len(learner.kb.trials()) == 1 and interaction.summary()["refined"] == 0


def test_a_refinement_never_learns_a_gesture_the_som_takes_for_new(rig):
    ctx, interaction, imitation, events, wait_event, arbiter = rig
    learner = interaction.worker.learner
    _learn_square(imitation, wait_event)
    hits, fsnn = learner.som.hits.copy(), learner.fsnn.weights.copy()
    assert learner.trial(gesture("circle_cw", 0), "right", known_only=True) is None
    assert np.array_equal(learner.som.hits, hits) and np.array_equal(learner.fsnn.weights, fsnn)
    assert len(learner.kb.trials()) == 1
