"""The operator's keys, hubot/motion/estop and hubot/motion/mode, on their own path ahead of everything.

Each key has its own subscriber. An ``engage`` reaches the servo driver - which sends the
EStop frame at once - inside the Zenoh callback, before anything is logged, published or
handed to the coordinator. Mode words and the rest of the e-stop's work go through a small
queue to their own thread. Bad words are counted per key, logged at most once per 5 s, and
reported as one ``rejected`` event per key per 5 s with the count, never one event per word.
"""
from __future__ import annotations

import collections
import logging
import threading
import time
from typing import Callable

import zenoh

from common.errors import MessageError
from common.messages import parse_estop, parse_mode
from common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)

#: At most this many operator commands wait; under a flood the oldest mode words go first.
QUEUE_LENGTH = 64
REPORT_PERIOD_S = 5.0


class OperatorKeys:
    """Subscribes the e-stop and mode keys; ``engage`` calls ``estop_now`` on the Zenoh thread."""

    def __init__(self, session: zenoh.Session, estop_key: str, mode_key: str, *,
                 estop_now: Callable[[], None], on_estop: Callable[[str], None], on_mode: Callable[[str], None],
                 emit: Callable[..., None]) -> None:
        self._estop_now, self._on_estop, self._on_mode, self._emit = estop_now, on_estop, on_mode, emit
        self._queue: collections.deque[tuple[str, str]] = collections.deque(maxlen=QUEUE_LENGTH)
        self._cond = threading.Condition()
        self._stop = False
        self.rejected: dict[str, int] = {estop_key: 0, mode_key: 0}
        self._reported: dict[str, tuple[float, int]] = {}
        self._last_error: dict[str, str] = {}
        self._rlog = RateLimitedLog(log, period_s=REPORT_PERIOD_S)
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="operator-keys", daemon=True)
        self._thread.start()
        self._subs = [session.declare_subscriber(estop_key, self._estop_sample),
                      session.declare_subscriber(mode_key, self._mode_sample)]

    @property
    def total_rejected(self) -> int:
        with self._lock:
            return sum(self.rejected.values())

    def _estop_sample(self, sample: zenoh.Sample) -> None:
        try:
            word = parse_estop(sample.payload.to_bytes())
        except MessageError as err:
            self._reject(str(sample.key_expr), err)
            return
        if word == "engage":
            self._estop_now()  # the EStop frame goes out here, before anything else happens
        self._push("estop", word)

    def _mode_sample(self, sample: zenoh.Sample) -> None:
        try:
            word = parse_mode(sample.payload.to_bytes())
        except MessageError as err:
            self._reject(str(sample.key_expr), err)
            return
        self._push("mode", word)

    def _push(self, kind: str, word: str) -> None:
        with self._cond:
            if kind == "estop":  # an e-stop word is never dropped for a mode word
                modes = [item for item in self._queue if item[0] == "mode"]
                if len(self._queue) == QUEUE_LENGTH and modes:
                    self._queue.remove(modes[0])
            self._queue.append((kind, word))
            self._cond.notify()

    def _reject(self, key: str, err: MessageError) -> None:
        with self._lock:
            self.rejected[key] = self.rejected.get(key, 0) + 1
            self._last_error[key] = str(err)
        self._rlog.warning(key, "rejected a payload on %s: %s", key, err)

    def _report_rejections(self) -> None:
        """One ``rejected`` event per key per period, with how many words it covers."""
        now = time.monotonic()
        with self._lock:
            counts, reasons = dict(self.rejected), dict(self._last_error)
        for key, total in counts.items():
            last_s, last_total = self._reported.get(key, (-REPORT_PERIOD_S, 0))
            if total > last_total and now - last_s >= REPORT_PERIOD_S:
                self._reported[key] = (now, total)
                self._emit("rejected", key=key, count=total - last_total, total=total, reason=reasons.get(key, ""))

    def _run(self) -> None:
        while True:
            with self._cond:
                if not self._queue and not self._stop:
                    self._cond.wait(timeout=1.0)
                if self._stop:
                    return
                item = self._queue.popleft() if self._queue else None
            if item is not None:
                kind, word = item
                try:
                    (self._on_estop if kind == "estop" else self._on_mode)(word)
                except Exception:  # a handler bug must not end the operator's path
                    log.exception("handling %s %s failed", kind, word)
            self._report_rejections()

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        with self._cond:
            self._stop = True
            self._cond.notify()
        self._thread.join(timeout=2.0)
