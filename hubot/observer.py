"""What a person watching the robot wants to know, kept up to date from Zenoh.

Subscribes to the motion events and state, the sim's truth (the gesture the person is
drawing, by the sim's own account) and the hand samples; turns each event into one
sentence (``story``) for the live view and the log.
"""
from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import zenoh

from common.config import Config
from common.keys import KeySpace
from common.messages import Event, HandSample, MotionState, SimTruth
from common.zenoh_session import Inbox, open_session

FRAME_MEMORY = 4000  # frames of "which gesture was the person drawing" kept for naming gestures


class RateMeter:
    """Events per second over the last few seconds."""

    def __init__(self, window_s: float = 3.0) -> None:
        self.window_s = window_s
        self.times: collections.deque[float] = collections.deque()

    def tick(self, now_s: float) -> None:
        self.times.append(now_s)
        while self.times and now_s - self.times[0] > self.window_s:
            self.times.popleft()

    def rate(self, now_s: float) -> float:
        while self.times and now_s - self.times[0] > self.window_s:
            self.times.popleft()
        return len(self.times) / self.window_s


@dataclass
class View:
    """A snapshot of the story so far (what the live view draws)."""

    mode: str = "?"
    behaviour: str = "?"
    estop: bool = False
    truth_gesture: str | None = None
    truth_phase: float | None = None
    person_visible: bool = False
    hand_found: bool = False
    recognition: dict[str, Any] = field(default_factory=dict)
    planning: str = "waiting for a gesture"
    camera_fps: float = 0.0
    sensing_fps: float = 0.0
    learned: dict[str, list[int]] = field(default_factory=dict)   # gesture (sim's name) -> nodes
    answered: dict[str, list[int]] = field(default_factory=dict)
    reproduced: dict[str, list[int]] = field(default_factory=dict)  # learned and played on the arm
    known_before: set[int] = field(default_factory=set)
    counts: collections.Counter = field(default_factory=collections.Counter)
    story: list[str] = field(default_factory=list)
    elapsed_s: float = 0.0


class Observer:
    """Keeps a :class:`View` current; ``on_line`` gets each new story sentence."""

    def __init__(self, cfg: Config, on_line: Callable[[str], None] | None = None,
                 known_nodes: set[int] | None = None, session: zenoh.Session | None = None) -> None:
        self.keys = KeySpace(cfg.zenoh.prefix)
        self.on_line = on_line
        self.t0 = time.monotonic()
        self._lock = threading.Lock()
        self.view = View(known_before=set(known_nodes or ()))
        self._gesture_at: collections.OrderedDict[int, str] = collections.OrderedDict()
        self._shown: str | None = None     # the sim's name of the gesture being learned or answered
        self._cam, self._hand = RateMeter(), RateMeter()
        self._own = session is None
        self.session = open_session(cfg.zenoh) if session is None else session
        self.inbox = Inbox()
        self._subs = [self.inbox.subscribe(self.session, self.keys.motion_events, Event.decode, self._on_event),
                      self.inbox.subscribe(self.session, self.keys.motion_state, MotionState.decode, self._on_state),
                      self.inbox.subscribe(self.session, self.keys.sim_truth, SimTruth.decode, self._on_truth),
                      self.inbox.subscribe(self.session, self.keys.sensing_hand, HandSample.decode, self._on_hand)]

    # -- inputs -------------------------------------------------------------------------------

    def _on_state(self, st: MotionState) -> None:
        with self._lock:
            self.view.mode, self.view.behaviour, self.view.estop = st.mode, st.behaviour, st.estop

    def _on_truth(self, t: SimTruth) -> None:
        now = time.monotonic()
        with self._lock:
            self._cam.tick(now)
            g = t.gesture or {}
            self.view.truth_gesture = g.get("name")
            self.view.truth_phase = g.get("phase")
            self.view.person_visible = bool(t.glove and t.glove.get("visible"))
            if t.frame >= 0 and g.get("name"):
                self._gesture_at[t.frame] = g["name"]
                while len(self._gesture_at) > FRAME_MEMORY:
                    self._gesture_at.popitem(last=False)

    def _on_hand(self, h: HandSample) -> None:
        with self._lock:
            self._hand.tick(time.monotonic())
            self.view.hand_found = h.found

    def gesture_name(self, first: int, last: int) -> str | None:
        """The gesture the sim says the person drew over camera frames first..last (the most frequent)."""
        names = collections.Counter(self._gesture_at[f] for f in range(first, last + 1) if f in self._gesture_at)
        return names.most_common(1)[0][0] if names else None

    def _on_event(self, e: Event) -> None:
        with self._lock:
            line = self._apply(e.type, e.detail)
            self.view.counts[e.type] += 1
            if line:
                stamp = time.strftime("%H:%M:%S", time.localtime(e.stamp))
                self.view.story.append(f"{stamp} {line}")
                del self.view.story[:-50]
        if line and self.on_line:
            self.on_line(f"{stamp} {line}")

    def _apply(self, kind: str, d: dict[str, Any]) -> str | None:
        """Update the view for one event; the sentence a person reads, or None for noise."""
        v = self.view
        shown = self._shown or "a gesture"
        if kind == "gesture":
            first, last = (d.get("frames") or [0, 0])[:2]
            self._shown = self.gesture_name(int(first), int(last))
            v.planning = "recognising and planning" if d.get("behaviour") in ("imitation", "trial") else "recognising"
            return (f"the person drew {self._shown or 'a gesture'!s} (sim's truth), {d.get('duration_s', '?')} s: "
                    f"the robot saw it")
        if kind == "trial" and d.get("source") == "refine":  # a known gesture's background trial, after its answer
            return (f"refined node {d.get('node')} in the background (SSGA-2 from its best, eq. 6): fitness "
                    f"{d.get('fitness')} ({d.get('mean_error_mm')} mm) in {d.get('plan_ms')} ms")
        if kind == "trial":
            node, new = d.get("node"), bool(d.get("new"))
            known = "new" if new else ("known from an earlier session" if node in v.known_before else "known")
            v.recognition = {"node": node, "status": known, "gesture": self._shown,
                             "quantisation_error": d.get("quantisation_error")}
            v.planning = (f"planned: fitness {d.get('fitness')}, {d.get('mean_error_mm')} mm mean error, "
                          f"{d.get('evaluations')} evaluations in {d.get('plan_ms')} ms; playing")
            v.learned.setdefault(shown, []).append(node)
            return (f"{shown} -> SOM node {node} ({known}); SSGA-2 plan fitness {d.get('fitness')} "
                    f"({d.get('mean_error_mm')} mm) in {d.get('plan_ms')} ms")
        if kind == "reproduced":
            v.planning = "reproduced; waiting for the next gesture"
            v.reproduced.setdefault(shown, []).append(d.get("node"))
            return f"the robot reproduced {shown} with its arm (node {d.get('node')})"
        if kind == "recognised":
            known = "known from an earlier session" if d.get("node") in v.known_before else "known"
            v.recognition = {"node": d.get("node"), "status": known, "gesture": self._shown,
                             "quantisation_error": d.get("quantisation_error")}
            how = f" ({d['answer'].replace('_', ' ')})" if d.get("answer") else ""
            v.planning = f"answering{how}"
            return f"the robot recognised {shown} as node {d.get('node')}; it answers{how}"
        if kind == "answering":
            arms = " and ".join(d.get("arms") or []) or "?"
            v.planning = f"answering on the {arms} arm{'s' if len(d.get('arms') or []) > 1 else ''}" + \
                (f" ({d['answer'].replace('_', ' ')})" if d.get("answer") else "")
            return None
        if kind == "answered":
            v.answered.setdefault(shown, []).append(d.get("node"))
            v.planning = "answered; waiting for the next gesture"
            how = f" ({d['answer'].replace('_', ' ')})" if d.get("answer") else ""
            return f"the robot answered {shown} with the motion of node {d.get('node')}{how}"
        if kind == "person_found":
            return f"the robot found the person after {d.get('sweeps', '?')} sweep(s)"
        if kind == "person_centred":
            return f"the person is centred in the head camera (error {d.get('error_px')} px)"
        if kind == "person_lost":
            return f"the robot lost the person ({d.get('lost_for_s')} s)"
        if kind == "base_turn":
            if "toward the person" in str(d.get("reason", "")):
                return f"the person is beyond the head's reach: the base turns {d.get('angle_rad')} rad toward them"
            return f"nobody in view after a full sweep: the base turns {d.get('angle_rad')} rad"
        if kind == "unknown_gesture":
            v.recognition = {"node": d.get("nearest_node"), "status": "unknown", "gesture": self._shown}
            return f"{shown} is not known (nearest node {d.get('nearest_node')})"
        if kind == "behaviour_changed":
            v.behaviour = d.get("behaviour", v.behaviour)
            return f"behaviour -> {d.get('behaviour')} ({d.get('reason', 'no reason given')})"
        if kind == "mode_changed":
            v.mode, v.behaviour = d.get("mode", v.mode), d.get("behaviour", v.behaviour)
            return f"mode {d.get('previous')} -> {d.get('mode')} (behaviour {d.get('behaviour')})"
        if kind in ("gesture_skipped", "trial_failed", "answer_failed"):
            return f"{kind.replace('_', ' ')}: {d.get('reason', d.get('frames'))}"
        if kind in ("peer_lost", "peer_up"):
            return f"{d.get('process')} {'lost' if kind == 'peer_lost' else 'is up'}"
        if kind == "estop":
            return f"e-stop {d.get('state')}"
        if kind == "started":
            return f"motion process started in {d.get('mode')}"
        return None

    # -- outputs ------------------------------------------------------------------------------

    def snapshot(self) -> View:
        """A copy of the view, safe to read while events arrive."""
        now = time.monotonic()
        with self._lock:
            v = self.view
            copy = View(**{k: getattr(v, k) for k in v.__dataclass_fields__})
            copy.learned = {k: list(x) for k, x in v.learned.items()}
            copy.answered = {k: list(x) for k, x in v.answered.items()}
            copy.reproduced = {k: list(x) for k, x in v.reproduced.items()}
            copy.story = list(v.story)
            copy.counts = collections.Counter(v.counts)
            copy.recognition = dict(v.recognition)
            copy.camera_fps, copy.sensing_fps = self._cam.rate(now), self._hand.rate(now)
            copy.elapsed_s = now - self.t0
        return copy

    def close(self) -> None:
        for s in self._subs:
            try:
                s.undeclare()
            except zenoh.ZError:
                pass
        self._subs = []
        if self._own:
            self.session.close()

