"""Events on hubot/motion/events, published from their own thread so no caller ever waits on the network.

``emit()`` only appends to a bounded queue (the oldest is dropped, and counted, if a stalled
subscriber holds the publisher back); the publisher thread puts with blocking congestion
control, so a slow reader delays only that thread - never the e-stop, the command stream or
a behaviour. Events are also logged.
"""
from __future__ import annotations

import collections
import logging
import threading
import time

import zenoh

from common.messages import Event

log = logging.getLogger("hubot.motion")

QUEUE_LENGTH = 1000


class EventSink:
    """A bounded queue of events and the thread that publishes them."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self._publisher = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        self._queue: collections.deque[bytes] = collections.deque()
        self._cond = threading.Condition()
        self._closing = False
        self.dropped = 0
        self.published = 0
        self._thread = threading.Thread(target=self._run, name="events", daemon=True)
        self._thread.start()

    def emit(self, kind: str, **detail: object) -> None:
        """Queue one event (and log it); never blocks."""
        log.info("event %s %s", kind, detail)
        payload = Event(type=kind, detail=dict(detail), stamp=time.time()).encode()
        with self._cond:
            if len(self._queue) >= QUEUE_LENGTH:
                self._queue.popleft()
                self.dropped += 1
            self._queue.append(payload)
            self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._queue and not self._closing:
                    self._cond.wait()
                if not self._queue:
                    return
                payload = self._queue.popleft()
            try:
                self._publisher.put(payload)
                self.published += 1
            except zenoh.ZError as err:  # the session is closing
                log.debug("event not published: %s", err)
                return

    def close(self, timeout_s: float = 1.0) -> None:
        """Publish what is queued (up to ``timeout_s``), then stop."""
        with self._cond:
            self._closing = True
            self._cond.notify()
        self._thread.join(timeout=timeout_s)
