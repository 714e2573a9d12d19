"""The one owner of what stops the robot: the e-stop latch, the safe hold and its evidence, the resume timer.

The servo driver asks it whether commands may flow and reports evidence to it; the coordinator
hears every change through one callback (on this module's own thread, so no bus or Zenoh thread
waits on a behaviour). An engage sets the latch and sends the EStop frame in the caller's thread,
before anything else: nothing here can delay it. A foreign command on our IDs is an attack: it
latches the e-stop, and only the operator releases it, once the bus has been quiet (docs/can.md).
"""
from __future__ import annotations

import logging
import threading
import time
from typing import Callable

log = logging.getLogger(__name__)

#: Who may have latched the e-stop.
OPERATOR, BUS, ATTACK = "operator", "bus", "attack"


class Safety:
    """E-stop latch (operator, bus or attack), safe hold with its evidence and clearing policy, resume timer."""

    def __init__(self, *, resume_after_s: float = 0.0, safe_hold_quiet_s: float = 2.0,
                 clock: Callable[[], float] = time.monotonic, emit: Callable[..., None] | None = None) -> None:
        self.resume_after_s, self.safe_hold_quiet_s = resume_after_s, safe_hold_quiet_s
        self.clock = clock
        self._emit = emit or (lambda kind, **detail: None)
        self._lock = threading.Lock()
        #: The send gate: read without the lock by the sender (a plain attribute, set first on an engage).
        self.latched = False
        self.source: str | None = None
        self.latch_reason = ""
        self.hold_reason: str | None = None
        #: Evidence of an attack or a forgery: counts per kind, and when the last one came.
        self.evidence: dict[str, int] = {}
        self._last_evidence_s: float | None = None
        self._last_attack_s: float | None = None
        self._resume_at: float | None = None
        self._send_engage: Callable[[], None] = lambda: None
        self._release: Callable[[Callable[[], None]], None] = lambda unlatch: unlatch()
        self._listeners: list[Callable[[], None]] = []
        self._changed = threading.Condition()
        self._pending = False
        self._closed = False
        self._notifier: threading.Thread | None = None

    # -- wiring ---------------------------------------------------------------------------------
    def attach(self, send_engage: Callable[[], None], release: Callable[[Callable[[], None]], None]) -> None:
        """The driver's frames: ``send_engage()`` puts an EStop frame out; ``release(unlatch)`` sends the
        release and calls ``unlatch`` where no command can slip between the two."""
        self._send_engage, self._release = send_engage, release

    def subscribe(self, listener: Callable[[], None]) -> None:
        """Call ``listener()`` after every change of the latch, the safe hold or the resume timer."""
        self._listeners.append(listener)
        if self._notifier is None:
            self._notifier = threading.Thread(target=self._notify_loop, name="safety-notify", daemon=True)
            self._notifier.start()

    def close(self) -> None:
        with self._changed:
            self._closed = True
            self._changed.notify()
        if self._notifier is not None:
            self._notifier.join(timeout=2.0)

    # -- the e-stop latch -------------------------------------------------------------------------
    def engage(self, source: str = OPERATOR, reason: str = "") -> None:
        """Latch: the gate closes and the EStop frame goes out first; the rest is bookkeeping."""
        first = not self.latched
        self.latched = True
        self._send_engage()
        if not first:
            return
        with self._lock:
            self.source, self.latch_reason = source, reason or source
            self._resume_at = None
        log.warning("e-stop latched (%s%s)", source, f": {reason}" if reason else "")
        self._changed_now()

    def release(self) -> tuple[bool, str]:
        """The operator's release; refused while an attacker spoke within the quiet spell. (done, why)."""
        now = self.clock()
        with self._lock:
            if not self.latched:
                return False, "the e-stop is not latched"
            if self._last_attack_s is not None and now - self._last_attack_s < self.safe_hold_quiet_s:
                why = (f"foreign frames on the bus {now - self._last_attack_s:.1f} s ago: released only after "
                       f"{self.safe_hold_quiet_s:g} s without one")
                return False, why
        self._release(self._unlatch)
        with self._lock:
            self.source, self.latch_reason = None, ""
            self._start_resume_locked(now)
        log.warning("e-stop released")
        self._changed_now()
        return True, "released"

    def _unlatch(self) -> None:
        self.latched = False

    def commands_allowed(self) -> bool:
        return not self.latched

    # -- evidence and the safe hold ---------------------------------------------------------------
    def attack(self, kind: str, reason: str) -> None:
        """A controller frame this process did not send: latch the e-stop (every servo stops)."""
        with self._lock:
            self._count_locked(kind)
            self._last_attack_s = self.clock()
        self.engage(ATTACK, reason)

    def forged(self, kind: str, reason: str) -> bool:
        """A state or heartbeat no single servo can have sent: hold the measured pose. True if the hold began."""
        with self._lock:
            self._count_locked(kind)
            began = self.hold_reason is None
            self.hold_reason = reason
            if began:
                self._resume_at = None
        if began:
            self._changed_now()
        return began

    def _count_locked(self, kind: str) -> None:
        self.evidence[kind] = self.evidence.get(kind, 0) + 1
        self._last_evidence_s = self.clock()

    @property
    def holding(self) -> bool:
        return self.hold_reason is not None

    def tick(self, now_s: float) -> None:
        """The clearing policy: a safe hold ends after ``safe_hold_quiet_s`` with no new evidence."""
        if self.hold_reason is None:
            return
        with self._lock:
            if self.hold_reason is None or self._last_evidence_s is None \
                    or now_s - self._last_evidence_s < self.safe_hold_quiet_s:
                return
            quiet_s, evidence = now_s - self._last_evidence_s, sum(self.evidence.values())
            self.hold_reason = None
            self._start_resume_locked(now_s)
        self._emit("safe_hold_cleared", quiet_s=round(quiet_s, 1), evidence=evidence)
        self._changed_now()

    def clear_hold(self) -> None:
        """End the safe hold now (a test, or an operator who knows better)."""
        with self._lock:
            if self.hold_reason is None:
                return
            self.hold_reason = None
            self._start_resume_locked(self.clock())
        self._changed_now()

    # -- what the coordinator obeys ---------------------------------------------------------------
    def holds(self) -> dict[str, str]:
        """The holds in force: ``estop`` and ``safe_hold``, each with its reason."""
        with self._lock:
            out = {}
            if self.latched:
                out["estop"] = f"e-stop latched ({self.latch_reason or self.source})"
            if self.hold_reason is not None:
                out["safe_hold"] = f"servo driver safe hold ({self.hold_reason})"
            return out

    def gate(self, now_s: float) -> str | None:
        """Why the robot must idle now (a hold, or the wait before resuming), or None."""
        holds = self.holds()
        if holds:
            return next(iter(holds.values()))
        with self._lock:
            if self._resume_at is not None:
                if now_s < self._resume_at:
                    return "holding before resuming"
                self._resume_at = None
        return None

    def resuming(self) -> bool:
        with self._lock:
            return self._resume_at is not None

    def skip_resume(self) -> None:
        """The operator put a mode: restart at once after a release."""
        with self._lock:
            self._resume_at = None

    def _start_resume_locked(self, now_s: float) -> None:
        if not self.latched and self.hold_reason is None:
            self._resume_at = now_s + self.resume_after_s

    def report(self) -> dict:
        with self._lock:
            return {"estop": self.latched, "estop_source": self.source, "safe_hold": self.hold_reason is not None,
                    "hold_reason": self.hold_reason, "evidence": dict(self.evidence)}

    # -- notification -----------------------------------------------------------------------------
    def _changed_now(self) -> None:
        with self._changed:
            self._pending = True
            self._changed.notify()

    def _notify_loop(self) -> None:
        while True:
            with self._changed:
                while not self._pending and not self._closed:
                    self._changed.wait()
                if self._closed:
                    return
                self._pending = False
            for listener in list(self._listeners):
                try:
                    listener()
                except Exception:  # a listener's bug must not end the notifications
                    log.exception("safety listener failed")
