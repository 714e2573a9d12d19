"""What the two gesture behaviours share while they face the person: the head kept on them (still
while a gesture is drawn), presence, a pending suggestion, and handing each hand sample to the
gesture worker with the behaviour's own job."""
from __future__ import annotations

import threading
from typing import Any

from common.config.behaviour import BehaviourConfig
from common.messages import HandSample, HumanObservation
from common.modes import BehaviourName
from motion_cpu.actuation.arbiter import Channel
from motion_cpu.behaviour.base import LOOK_HERE_FIRST, BehaviourContext, Suggestion
from motion_cpu.behaviour.gestures import GestureWorker, Job, LookAhead
from motion_cpu.behaviour.head_servo import HeadServo
from motion_cpu.behaviour.presence import Presence
from motion_cpu.behaviour.steady_head import SteadyHead


class FacingBehaviour:
    """Base of interaction and imitation; a subclass sets ``name``, ``what`` and ``job()``."""

    name: BehaviourName
    #: How the worker's events name this behaviour's job ("answer", "trial").
    what: str

    def __init__(self, ctx: BehaviourContext, worker: GestureWorker, head: HeadServo, cfg: BehaviourConfig) -> None:
        self.ctx, self.worker, self.head, self.cfg = ctx, worker, head, cfg
        self._lock = threading.Lock()
        self._pending: Suggestion | None = None
        self._head = SteadyHead(head.request, lambda: worker.segmenter.active or worker.busy)
        self.presence = Presence(worker.learner.image_size)

    @property
    def owner(self) -> str:
        return self.name.value

    def job(self) -> Job:
        raise NotImplementedError

    def ahead(self) -> LookAhead | None:
        """What starts on a gesture before it ends (none by default)."""
        return None

    def suggest(self, suggestion: Suggestion) -> None:
        """Offer the next behaviour (returned by the next tick)."""
        with self._lock:
            self._pending = suggestion

    def enter(self, now_s: float, payload: Any = None) -> None:
        with self._lock:
            self._pending = None
        self.presence.reset(now_s)
        self.ctx.arbiter.claim(self.owner, Channel.HEAD, self._head)

    def exit(self, now_s: float) -> None:
        self.worker.cancel()
        self.ctx.arbiter.release(self.owner)

    def on_hand(self, sample: HandSample) -> None:
        self.presence.hand(sample, self.ctx.clock())
        self.worker.feed(sample, self.what, self.job(), self.ahead())

    def on_human(self, obs: HumanObservation) -> None:
        now = self.ctx.clock()
        self.head.update(obs, now)
        self.presence.human(obs, now)

    def tick(self, now_s: float) -> Suggestion | None:
        """Free finished clips; the pending suggestion, else search once the person is gone."""
        self.worker.player.tick(now_s)
        with self._lock:
            pending, self._pending = self._pending, None
        if pending is not None:
            return pending
        lost_s = self.presence.lost_for_s(now_s)
        if not self.worker.busy and lost_s > self.cfg.person_lost_s:
            return Suggestion(BehaviourName.SEARCH, f"person out of view for {lost_s:.1f} s", payload=LOOK_HERE_FIRST)
        return None
