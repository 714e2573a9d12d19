"""The one CAN edge helper: a Notifier-driven receiver, a counted sender and fixed-rate schedules.

The sim's servo bank and the motion process's servo driver both use it, so receiving,
sending and pacing behave the same on both ends of the bus.
"""
from __future__ import annotations

import logging
import threading
import time
from typing import Callable, Iterator

import can

from common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)

#: A frame handler: the frame and its arrival time on the monotonic clock (s).
FrameHandler = Callable[[can.Message, float], None]
#: After a bus error the receive thread pauses this long, so a dead bus does not spin a core.
ERROR_PAUSE_S = 0.05
#: A frame's own timestamp older than this (or in the future) is not believed: it is timed on arrival.
MAX_BACKLOG_S = 1.0


def arrival_s(msg: can.Message, now_s: float, wall_s: float) -> float:
    """When the frame reached the bus interface, on the monotonic clock.

    python-can stamps each frame on reception (wall clock); a receiver that is behind (a
    flood, a stall) still times heartbeats and watchdogs by when frames came, not by when
    it got round to them.
    """
    age = wall_s - msg.timestamp
    return now_s - age if 0.0 <= age <= MAX_BACKLOG_S else now_s


class _HandlerListener(can.Listener):
    """Hands each frame to a handler; a handler bug or a bus error is counted and logged, never fatal."""

    def __init__(self, handler: FrameHandler, name: str) -> None:
        self.handler, self.name = handler, name
        self.frames = 0
        self.handler_errors = 0
        self.bus_errors = 0
        self._rlog = RateLimitedLog(log, period_s=5.0)

    def on_message_received(self, msg: can.Message) -> None:
        self.frames += 1
        try:
            self.handler(msg, arrival_s(msg, time.monotonic(), time.time()))
        except Exception:  # a bug in a handler must not end reception: count it, log its traceback
            self.handler_errors += 1
            if self.handler_errors in (1, 10, 100) or self.handler_errors % 1000 == 0:
                log.exception("%s: frame handler failed (%d so far)", self.name, self.handler_errors)

    def on_error(self, exc: Exception) -> None:
        self.bus_errors += 1
        self._rlog.warning("recv", "%s: CAN receive failed (%d so far): %s", self.name, self.bus_errors, exc)
        time.sleep(ERROR_PAUSE_S)


class Receiver:
    """python-can ``Notifier`` on one bus calling ``handler(msg, now_s)`` for every frame."""

    def __init__(self, bus: can.BusABC, handler: FrameHandler, name: str = "can-rx", timeout_s: float = 0.1) -> None:
        self.listener = _HandlerListener(handler, name)
        self.notifier = can.Notifier(bus, [self.listener], timeout=timeout_s)

    @property
    def frames(self) -> int:
        return self.listener.frames

    @property
    def errors(self) -> int:
        """Bus errors plus handler failures."""
        return self.listener.bus_errors + self.listener.handler_errors

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the receive thread (joined with a deadline); idempotent."""
        if not self.notifier.stopped:
            self.notifier.stop(timeout=timeout_s)


class Sender:
    """Sends frames on one bus under a lock (one writer at a time); failures are counted and logged rate-limited."""

    def __init__(self, bus: can.BusABC, name: str = "can-tx") -> None:
        self.bus, self.name = bus, name
        self.errors = 0
        self.sent = 0
        self.lock = threading.Lock()
        self._rlog = RateLimitedLog(log, period_s=5.0)

    def send(self, msg: can.Message, allow: Callable[[], bool] | None = None) -> bool:
        """Send one frame; with ``allow``, only if it still says yes once the bus is ours (checked under the lock)."""
        with self.lock:
            if allow is not None and not allow():
                return False
            try:
                self.bus.send(msg)
            except (can.CanError, OSError, ValueError) as err:
                self.errors += 1
                self._rlog.warning("send", "%s: CAN send failed (%d so far): %s", self.name, self.errors, err)
                return False
            self.sent += 1
            return True

    def send_batch(self, frames: list[can.Message], allow: Callable[[], bool] | None = None) -> int:
        """Several frames in one write where the bus can (the bridge client's ``send_many``), else one by one.

        ``allow`` is asked once, under the lock, for the whole batch; the number of frames sent (all or none
        on a bus that batches).
        """
        if not frames:
            return 0
        many = getattr(self.bus, "send_many", None)
        if many is None:
            return sum(self.send(m, allow) for m in frames)
        with self.lock:
            if allow is not None and not allow():
                return 0
            try:
                many(frames)
            except (can.CanError, OSError, ValueError) as err:
                self.errors += 1
                self._rlog.warning("send", "%s: CAN send failed (%d so far): %s", self.name, self.errors, err)
                return 0
            self.sent += len(frames)
            return len(frames)


class Every:
    """A fixed-rate schedule on a clock: ``due(now_s)`` is true once per period, never in bursts."""

    def __init__(self, rate_hz: float, now_s: float) -> None:
        self.period_s = 1.0 / rate_hz
        self.next_s = now_s

    def due(self, now_s: float) -> bool:
        if now_s < self.next_s:
            return False
        self.next_s += self.period_s
        if self.next_s < now_s:  # fell behind by more than a period: do not burst to catch up
            self.next_s = now_s + self.period_s
        return True


class FixedRateLoop:
    """Paces a loop at ``rate_hz`` on the monotonic clock until ``stop`` is set; yields each tick's time.

    A tick that comes more than ``max_lag_s`` late (a loaded machine, SIGSTOP) drops the debt
    instead of racing to catch up; ``gap_s`` is the time since the previous tick, and
    ``scheduled_s`` the time the tick was due: exactly one period after the previous one (after a
    dropped debt, the time it restarted). Sample a trajectory at ``scheduled_s``, not at the clock:
    a tick that runs late must not make the samples uneven (a trajectory generator fed them would
    see the jitter as velocity).
    """

    def __init__(self, rate_hz: float, stop: threading.Event, max_lag_s: float = 0.25,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.period_s = 1.0 / rate_hz
        self.stop, self.max_lag_s, self.clock = stop, max_lag_s, clock
        self.gap_s = 0.0
        self.scheduled_s = 0.0
        self.overruns = 0

    def __iter__(self) -> Iterator[float]:
        next_s = self.clock()
        last_s: float | None = None
        while not self.stop.is_set():
            now = self.clock()
            self.gap_s = 0.0 if last_s is None else now - last_s
            self.scheduled_s = next_s
            last_s = now
            yield now
            next_s += self.period_s
            delay = next_s - self.clock()
            if delay < -self.max_lag_s:
                self.overruns += 1
                next_s = self.clock()
                delay = 0.0
            if delay > 0:
                self.stop.wait(delay)
