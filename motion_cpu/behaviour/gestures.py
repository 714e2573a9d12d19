"""What the two gesture behaviours share: the segmenter that cuts the hand stream into gestures, and
the worker thread that learns from or answers each gesture while the Zenoh threads stay free.

The running behaviour feeds hand samples with the job that handles a finished gesture (a
trial under imitation, an answer under interaction). SSGA-2 takes tens of ms and playback
seconds, so one gesture may wait while the robot is busy; a newer one replaces it.
``cancel()`` - a behaviour exits - drops what waits and stops what plays. A gesture that gets
no reproduction or answer is never dropped silently: ``skip()`` emits ``gesture_skipped`` with
why (replaced, its behaviour ended first, its playing stopped) and counts it. A behaviour may also
give a look-ahead: it gets the gesture the segmenter expects once the hand comes to rest, on
the worker thread while nothing else waits, and can start on it before the gesture ends.

A second thread runs low-priority background jobs (interaction's refinement of a gesture it
answered: a learning trial whose motion is not played). One waits at most, a newer one replaces it;
it starts only once no gesture waits and the running job has started its motion (``moving()``), so
it never delays a recognition or an answer's preparation, and it runs at a lower CPU priority
(``BACKGROUND_NICE``). Its planning runs in a child process (``plan_elsewhere``): in a thread, even
with the motion process's 0.2 ms GIL switch interval, it made a 100 Hz loop late by 8-15 ms at p99
(``docs/benchmarks.md``, "The trial loop").
"""
from __future__ import annotations

import logging
import os
import queue
import threading
import time
from typing import Callable

from common.messages import HandSample
from motion_cpu.actuation.player import Player
from motion_cpu.behaviour.base import Emit
from motion_cpu.learning.learner import ImitationLearner
from motion_cpu.learning.planning_process import PlanningProcess, PlanningProcessError
from motion_cpu.learning.segmentation import Gesture, GestureSegmenter

log = logging.getLogger(__name__)

#: A job: handles one gesture; ``alive()`` turns false once the job is cancelled.
Job = Callable[[Gesture, Callable[[], bool]], None]
#: A look-ahead: prepares for a gesture that will probably end soon (its result is the job's to check).
LookAhead = Callable[[Gesture], None]
#: ``what`` of a queued look-ahead (never in an event).
_AHEAD = ""
#: How much nicer than the process the background thread runs (Linux: a thread's own nice value).
BACKGROUND_NICE = 10


def _lower_priority() -> None:
    """Make the calling thread nicer by BACKGROUND_NICE (a no-op where threads have no nice value of their own)."""
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + BACKGROUND_NICE))
    except (AttributeError, OSError) as err:
        log.info("background jobs run at the process's priority: %s", err)


class GestureWorker:
    """The segmenter and the worker thread of the gesture behaviours."""

    def __init__(self, learner: ImitationLearner, segmenter: GestureSegmenter, player: Player, emit: Emit) -> None:
        self.learner, self.segmenter, self.player, self._emit = learner, segmenter, player, emit
        self._queue: queue.Queue[tuple[int, str, Gesture, Job]] = queue.Queue(maxsize=1)
        self._lock = threading.Lock()
        self._generation = 0
        self._stop = threading.Event()
        self.skipped = 0
        self.wrong_size = 0
        self.busy = False
        #: From a gesture's end in ``feed`` to its job starting, last gesture (ms).
        self.last_wait_ms: float | None = None
        self._queued_at: float | None = None
        #: Background jobs (name, job): at most one waits.
        self._background: queue.Queue[tuple[str, Callable[[], None]]] = queue.Queue(maxsize=1)
        #: Set while no gesture waits and no job is before its motion: background jobs may start.
        self._settled = threading.Event()
        self._settled.set()
        self._preparing = False
        self.background_busy = False
        self.background_dropped = 0
        #: Background planning off this process's GIL (started on first use); in-thread if it fails.
        self.planning = PlanningProcess()
        self.planned_in_thread = 0
        self._thread = threading.Thread(target=self._run, name="gestures", daemon=True)
        self._thread.start()
        self._background_thread = threading.Thread(target=self._run_background, name="gestures-background",
                                                   daemon=True)
        self._background_thread.start()

    def feed(self, sample: HandSample, what: str, job: Job, ahead: LookAhead | None = None) -> None:
        """Feed one hand sample; a finished gesture is queued with ``job`` (``what`` names it in events).

        With ``ahead``, the gesture expected once the hand has come to rest is given to it first.
        """
        if (sample.width, sample.height) != self.learner.image_size:
            self.wrong_size += 1
            if self.wrong_size == 1:
                log.warning("hand samples are %dx%d but learning is set up for %dx%d "
                            "(segmentation.image_width_px/height_px): ignoring them",
                            sample.width, sample.height, *self.learner.image_size)
            return
        gesture = self.segmenter.feed(sample)
        if gesture is not None:
            self.submit(gesture, what, job)
        elif ahead is not None and (candidate := self.segmenter.take_candidate()) is not None:
            self._look_ahead(candidate, ahead)

    def _look_ahead(self, candidate: Gesture, ahead: LookAhead) -> None:
        """Queue a look-ahead unless a gesture waits (a look-ahead never replaces one)."""
        with self._lock:
            generation = self._generation
        try:
            self._queue.put_nowait((generation, _AHEAD, candidate, lambda g, alive: ahead(g)))
        except queue.Full:
            pass

    def submit(self, gesture: Gesture, what: str, job: Job) -> None:
        """Queue a gesture for ``job``; a gesture already waiting is replaced (and counted)."""
        with self._lock:
            generation = self._generation
        try:
            _, stale_what, stale, _ = self._queue.get_nowait()
        except queue.Empty:
            stale = None
        if stale is not None and stale_what != _AHEAD:
            self.skip(stale, "a newer gesture ended while the robot was busy")
        self._queued_at = time.perf_counter()
        try:
            self._queue.put_nowait((generation, what, gesture, job))
        except queue.Full:  # another thread queued one in between: this one is the newer
            self.skip(gesture, "another gesture was queued at the same moment")
        self._update_settled()

    def _update_settled(self) -> None:
        with self._lock:
            quiet = not self._preparing and not self.waiting()
            (self._settled.set if quiet else self._settled.clear)()

    def moving(self) -> None:
        """Called by a job once its motion has started: what is latency-critical in it is done."""
        with self._lock:
            self._preparing = False
        self._update_settled()

    def background(self, what: str, job: Callable[[], None]) -> None:
        """Queue a low-priority job (``what`` names it in a ``{what}_failed`` event); one waiting is replaced.

        It starts once no gesture waits and the running job has started its motion (``moving()``).
        """
        try:
            self._background.get_nowait()
        except queue.Empty:
            pass
        else:
            self.background_dropped += 1
            log.info("a waiting %s was replaced by a newer one", what)
        try:
            self._background.put_nowait((what, job))
        except queue.Full:  # only this method queues, from the worker thread; counted all the same
            self.background_dropped += 1

    def plan_elsewhere(self, fn: Callable, *args):
        """``fn(*args)`` in the planning process; in this thread if that process cannot (said once, counted)."""
        try:
            return self.planning.run(fn, *args)
        except PlanningProcessError as err:
            self.planned_in_thread += 1
            if self.planned_in_thread == 1:
                log.error("background planning runs in the motion process instead: %s", err)
            return fn(*args)

    def background_waiting(self) -> bool:
        """Whether a background job waits or runs."""
        return self.background_busy or not self._background.empty()

    def skip(self, gesture: Gesture, reason: str, **detail) -> None:
        """Say that ``gesture`` gets no (complete) reproduction or answer, and why: a ``gesture_skipped`` event."""
        self.skipped += 1
        self._emit("gesture_skipped", reason=reason, frames=[gesture.first_frame, gesture.last_frame], **detail)

    def waiting(self) -> bool:
        """Whether a finished gesture waits for its job (a look-ahead does not count)."""
        with self._queue.mutex:
            return any(what != _AHEAD for _, what, _, _ in self._queue.queue)

    def cancel(self) -> None:
        """Drop the waiting gesture and the one in progress, stop playing, end the gesture being cut."""
        with self._lock:
            self._generation += 1
        try:
            _, what, waiting, _ = self._queue.get_nowait()
        except queue.Empty:
            pass
        else:
            if what != _AHEAD:
                self.skip(waiting, f"the behaviour ended before its {what} started")
        self._update_settled()
        self.segmenter.flush()
        self.player.stop()

    def _alive(self, generation: int) -> Callable[[], bool]:
        def alive() -> bool:
            with self._lock:
                return generation == self._generation and not self._stop.is_set()
        return alive

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                generation, what, gesture, job = self._queue.get(timeout=0.2)
            except queue.Empty:
                continue
            alive = self._alive(generation)
            if not alive():
                if what != _AHEAD:
                    self.skip(gesture, f"the behaviour ended before its {what} started")
                continue
            if what == _AHEAD:
                try:
                    job(gesture, alive)
                except Exception:  # only a head start: the gesture's own job does it again
                    log.exception("look-ahead on a gesture failed")
                continue
            if self._queued_at is not None:
                self.last_wait_ms = (time.perf_counter() - self._queued_at) * 1e3
            self._emit("gesture", behaviour=what, frames=[gesture.first_frame, gesture.last_frame],
                       duration_s=round(gesture.duration_s, 2), samples=len(gesture.path_uv))
            self.busy = True
            with self._lock:
                self._preparing = True
            try:
                job(gesture, alive)
            except Exception:  # a failure must not end the behaviour; the knowledge base rolled a trial back
                log.exception("%s of a gesture failed", what)
                self._emit(f"{what}_failed", frames=[gesture.first_frame, gesture.last_frame])
            finally:
                self.busy = False
                with self._lock:
                    self._preparing = False
                self._update_settled()

    def _run_background(self) -> None:
        _lower_priority()
        while not self._stop.is_set():
            try:
                what, job = self._background.get(timeout=0.2)
            except queue.Empty:
                continue
            self.background_busy = True
            try:
                while not self._settled.wait(0.2):  # after the gesture that waits has started its motion
                    if self._stop.is_set():
                        return
                if self._stop.is_set():
                    return
                job()
            except Exception:  # a failed refinement changes nothing the robot does; the trial was rolled back
                log.exception("%s failed", what)
                self._emit(f"{what}_failed")
            finally:
                self.background_busy = False

    def wait_played(self, end_s: float, alive: Callable[[], bool]) -> bool:
        """Wait until a clip set has played (True) or the job was cancelled (False)."""
        while time.monotonic() < end_s:
            if not alive():
                return False
            self._stop.wait(0.02)
        return alive()

    def close(self) -> None:
        """Stop the worker (joined with a deadline); a trial being committed finishes first."""
        self._stop.set()
        self.player.stop()
        self._thread.join(timeout=5.0)
        self._background_thread.join(timeout=5.0)
        self.planning.close()
