"""The one place that decides what the robot does: the requested mode, the running behaviour, the
e-stop, safe holds and lost peers, and the ``auto`` policy (docs/behaviour.md).

A small explicit state machine. What runs is, in order of precedence:
1. ``idle`` (hold the measured pose) while the e-stop is latched or the servo driver is in a
   safe hold, and for ``behaviour.resume_after_s`` after either ends: all three are decided by
   :class:`~motion_cpu.actuation.safety.Safety`, which tells the coordinator of every change;
2. ``search`` while a peer the behaviours need (sensing) is gone, until it returns or the
   operator puts a mode;
3. the behaviour the mode pins (search, interaction, imitation); under ``auto``, the one the
   auto policy reached: search -> (person centred) interaction -> (novel gesture) imitation ->
   (trial done) interaction; (person lost) -> search.
Every change calls ``exit()`` on the old behaviour and ``enter()`` on the new one and is a
``behaviour_changed`` event with its reason.
"""
from __future__ import annotations

import logging
import threading
import time
from typing import Any, Mapping

from common.config.behaviour import BehaviourConfig
from common.messages import HandSample, HumanObservation
from common.modes import BehaviourName, Mode
from motion_cpu.actuation.safety import Safety
from motion_cpu.behaviour.base import Behaviour, BehaviourContext, Suggestion

log = logging.getLogger(__name__)

#: Peers whose loss makes the behaviours fall back to human search.
NEEDED_PEERS = ("sensing",)


class IdleBehaviour:
    """Nothing runs: every channel is free and holds the measured pose."""

    name = BehaviourName.IDLE

    def __init__(self, ctx: BehaviourContext) -> None:
        self.ctx = ctx

    def enter(self, now_s: float, payload: Any = None) -> None:
        self.ctx.arbiter.release_all()
        self.ctx.arbiter.hold(self.ctx.measured())

    def exit(self, now_s: float) -> None:
        self.ctx.arbiter.rest()  # channels the next behaviour leaves free go back to rest, smoothly

    def on_hand(self, sample: HandSample) -> None:
        pass

    def on_human(self, obs: HumanObservation) -> None:
        pass

    def tick(self, now_s: float) -> Suggestion | None:
        return None

    def summary(self) -> dict[str, Any]:
        return {}


class Coordinator:
    """Owns mode, running behaviour, holds and the auto policy; thread-safe entry points."""

    def __init__(self, ctx: BehaviourContext, behaviours: Mapping[BehaviourName, Behaviour], mode: Mode | str,
                 cfg: BehaviourConfig, safety: Safety | None = None) -> None:
        self.ctx, self.cfg = ctx, cfg
        #: The holds and the resume timer are the safety's; the coordinator only obeys them.
        self._owns_safety = safety is None
        self.safety = safety or Safety(resume_after_s=cfg.resume_after_s, safe_hold_quiet_s=cfg.safe_hold_quiet_s,
                                       clock=ctx.clock)
        self.behaviours: dict[BehaviourName, Behaviour] = dict(behaviours)
        self.behaviours.setdefault(BehaviourName.IDLE, IdleBehaviour(ctx))
        missing = {BehaviourName.SEARCH, BehaviourName.INTERACTION, BehaviourName.IMITATION} - set(self.behaviours)
        if missing:
            raise ValueError(f"coordinator needs every behaviour; missing {sorted(b.value for b in missing)}")
        self._lock = threading.RLock()
        self.mode = Mode(mode)
        self._auto = BehaviourName.SEARCH
        self._peers_missing: set[str] = set()  # only a loss counts: a stack may run without sensing
        #: A lost peer sends the robot to search until it returns or the operator puts a mode.
        self._fallback = False
        self._running: Behaviour = self.behaviours[BehaviourName.IDLE]
        self.reason = "starting"
        self.changes = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.safety.subscribe(self._on_safety)

    # -- what runs -------------------------------------------------------------------------------
    @property
    def behaviour(self) -> BehaviourName:
        with self._lock:
            return self._running.name

    def _desired(self, now_s: float) -> tuple[BehaviourName, str]:
        why = self.safety.gate(now_s)
        if why is not None:
            return BehaviourName.IDLE, why
        if self._peers_missing and self._fallback:
            return BehaviourName.SEARCH, f"{', '.join(sorted(self._peers_missing))} not available"
        if self.mode is not Mode.AUTO:
            return BehaviourName(self.mode.value), f"mode {self.mode.value}"
        return self._auto, "auto"

    def _switch(self, target: BehaviourName, reason: str, now_s: float, payload: Any = None) -> None:
        if target == self._running.name:
            return
        previous = self._running
        previous.exit(now_s)
        self._running = self.behaviours[target]
        self.reason = reason
        self.changes += 1
        self._running.enter(now_s, payload)
        log.info("behaviour %s -> %s (%s)", previous.name.value, target.value, reason)
        self.ctx.emit("behaviour_changed", previous=previous.name.value, behaviour=target.value,
                      mode=self.mode.value, reason=reason)

    def _settle(self, now_s: float, reason: str | None = None) -> None:
        target, why = self._desired(now_s)
        self._switch(target, reason or why, now_s)

    # -- inputs ----------------------------------------------------------------------------------
    def request_mode(self, mode: Mode | str) -> tuple[Mode, BehaviourName]:
        """The operator's mode put: a pinned mode holds until another put; ``auto`` hands control back."""
        now = self.ctx.clock()
        with self._lock:
            previous = self.mode
            self.mode = Mode(mode)
            if self.mode is Mode.AUTO and previous is not Mode.AUTO:
                self._auto = BehaviourName.SEARCH
            self.safety.skip_resume()  # a put restarts a behaviour at once after a release
            self._fallback = False  # the operator knows best: a put overrides a lost peer's fallback
            self._settle(now, f"mode {self.mode.value} put by the operator")
            return previous, self._running.name

    def _on_safety(self) -> None:
        """The safety's one callback: a latch, a safe hold or a resume changed; idle or resume now."""
        with self._lock:
            self._settle(self.ctx.clock())

    def peer(self, process: str, up: bool) -> None:
        """A peer's liveliness changed; losing sensing falls back to search, its return resumes."""
        if process not in NEEDED_PEERS:
            return
        now = self.ctx.clock()
        with self._lock:
            if up:
                self._peers_missing.discard(process)
                self._fallback = bool(self._peers_missing) and self._fallback
                reason = f"{process} back"
            else:
                self._peers_missing.add(process)
                self._fallback = True
                self._auto = BehaviourName.SEARCH
                reason = f"{process} lost"
            self._settle(now, reason if self._desired(now)[0] != self._running.name else None)

    def on_hand(self, sample: HandSample) -> None:
        with self._lock:
            running = self._running
        running.on_hand(sample)

    def on_human(self, obs: HumanObservation) -> None:
        self.ctx.human = obs
        with self._lock:
            running = self._running
        running.on_human(obs)

    # -- time ------------------------------------------------------------------------------------
    def tick(self, now_s: float | None = None) -> None:
        """Run the behaviour's tick, follow its suggestion under auto, apply resumes."""
        now = self.ctx.clock() if now_s is None else now_s
        with self._lock:
            self._settle(now)
            suggestion = self._running.tick(now)
            if suggestion is None or self.mode is not Mode.AUTO:
                return
            if self.safety.gate(now) is not None or (self._peers_missing and self._fallback):
                return
            self._auto = suggestion.behaviour
            self._switch(suggestion.behaviour, suggestion.reason, now, suggestion.payload)

    def start(self) -> "Coordinator":
        """Enter the first behaviour and tick on a thread at ``behaviour.tick_rate_hz``."""
        self.tick()
        self._thread = threading.Thread(target=self._run, name="coordinator", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        period = 1.0 / self.cfg.tick_rate_hz
        while not self._stop.wait(period):
            try:
                self.tick()
            except Exception:  # a behaviour bug must not end coordination; it is logged with its traceback
                log.exception("behaviour tick failed")

    def close(self) -> None:
        """Stop ticking and exit the running behaviour (its channels are released)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        with self._lock:
            self._running.exit(time.monotonic())
        if self._owns_safety:
            self.safety.close()

    def summary(self) -> dict[str, Any]:
        """For hubot/motion/state: what runs and why, the holds, and each behaviour's summary."""
        with self._lock:
            return {"mode": self.mode.value, "behaviour": self._running.name.value, "reason": self.reason,
                    "holds": self.safety.holds(), "auto": self._auto.value, "changes": self.changes,
                    "peers_missing": sorted(self._peers_missing),
                    "channels": self.ctx.arbiter.owners(),
                    "behaviours": {name.value: b.summary() for name, b in self.behaviours.items()
                                   if name is not BehaviourName.IDLE}}
