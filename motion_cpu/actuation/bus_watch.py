"""What the controller believes about each servo, and why it distrusts a frame.

The bus is hostile: a JointState may come from a forger as well as from the servo. A
node's frames must count up by one (two sources for one node break the sequence) and its
position may not move faster than the servo can (``max_velocity_rad_s``). Events go out
through :class:`EventLimiter`: at most one per kind per second, with counts.
"""
from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

from common.can import protocol as proto
from common.can.plausibility import JUMP_SLACK, RANGE_MARGIN_RAD, RESYNC_FRAMES, step_limit_rad
from common.joints import Joint

log = logging.getLogger(__name__)

#: ``emit(kind, **detail)``: how the driver raises an event (the motion process publishes it).
Emit = Callable[..., None]

#: This many sequence breaks of one node within the window mean two sources (a reboot makes one).
SEQUENCE_BREAKS_FORGED = 3
SEQUENCE_WINDOW_S = 1.0
#: Commands (re)start to a servo only after this many state frames in sequence that agree with each other.
TRUST_FRAMES = 3


@dataclass
class JointHealth:
    """What the controller knows of one servo (joint or wheel) from its state and heartbeat frames."""

    node_id: int
    name: str = ""
    wheel: bool = False
    max_velocity_rad_s: float = 0.0
    lower_rad: float = -math.inf
    upper_rad: float = math.inf
    position_rad: float | None = None
    velocity_rad_s: float | None = None
    #: A CiA 402 drive's held set-point (its master's last target); a restart begins there, not at
    #: the measured pose, so the commanded stream never steps back to where the drive lags.
    hold_rad: float | None = None
    watchdog_hold: bool = False
    estop_latched: bool = False
    clamped: bool = False
    last_state_s: float | None = None
    last_heartbeat_s: float | None = None
    heartbeat_state: str = "unknown"
    #: Liveness as last evaluated by the command loop (a lost servo is not streamed to).
    alive_flag: bool = False
    ever_alive: bool = False
    #: Commands go to it now (re-seeded from its measured pose when this turns on).
    streaming: bool = False
    state_counter: int | None = None
    hb_counter: int | None = None
    breaks: deque = field(default_factory=lambda: deque(maxlen=16))
    implausible_run: int = 0
    #: The last implausible frame: (position or velocity, time); a resync needs a consistent run.
    candidate: tuple[float, float] | None = None
    #: State frames in a row that follow each other in counter and position (whoever sent them).
    consistent_run: int = 0
    last_frame: tuple[float, float] | None = None
    #: A CiA 402 drive's state (``can.protocol = cia402``): its name, whether it is in Operation Enabled and
    #: its last EMCY code; None/False on the Hubot protocol.
    drive_state: str | None = None
    drive_enabled: bool = False
    last_emcy: str | None = None

    def alive(self, now_s: float, timeout_s: float) -> bool:
        return self.last_heartbeat_s is not None and now_s - self.last_heartbeat_s <= timeout_s

    def forget(self) -> None:
        """Start afresh (a servo that returns after a loss may have rebooted anywhere)."""
        self.state_counter = self.hb_counter = None
        self.breaks.clear()
        self.implausible_run = 0
        self.candidate = None
        self.consistent_run = 0
        self.last_frame = None


def new_health(joint: Joint) -> JointHealth:
    wheel = joint.group == "base"
    return JointHealth(joint.node_id, joint.name, wheel, joint.max_velocity_rad_s,
                       -math.inf if wheel else joint.lower_rad, math.inf if wheel else joint.upper_rad)


def sequence_break(h: JointHealth, counter: int, last: int | None, now_s: float) -> bool:
    """Record a counter that does not follow ``last``; True when the breaks say two sources share the node."""
    if last is None or counter == (last + 1) & 0xFF:
        return False
    h.breaks.append(now_s)
    while h.breaks and now_s - h.breaks[0] > SEQUENCE_WINDOW_S:
        h.breaks.popleft()
    return len(h.breaks) >= SEQUENCE_BREAKS_FORGED


def follow_run(h: JointHealth, frame: proto.JointStateFrame | proto.WheelStateFrame, last_counter: int | None,
               now_s: float) -> bool:
    """Whether a frame follows its predecessor (next counter, reachable position); counts the run of such frames."""
    value = frame.velocity_rad_s if h.wheel else frame.position_rad
    follows = (last_counter is not None and frame.counter == (last_counter + 1) & 0xFF and h.last_frame is not None
               and (h.wheel or abs(value - h.last_frame[0]) <= _step_limit(h, now_s - h.last_frame[1])))
    h.consistent_run = h.consistent_run + 1 if follows else 0
    h.last_frame = (value, now_s)
    return follows


def trusted(h: JointHealth) -> bool:
    return h.consistent_run >= TRUST_FRAMES


def suspect(h: JointHealth, now_s: float) -> bool:
    """A sequence break within the window: another source may be speaking for this node."""
    return any(now_s - t <= SEQUENCE_WINDOW_S for t in h.breaks)


def _step_limit(h: JointHealth, dt_s: float) -> float:
    return step_limit_rad(h.max_velocity_rad_s, dt_s)


def resync_run(h: JointHealth, frame: proto.JointStateFrame | proto.WheelStateFrame, now_s: float) -> bool:
    """Count an implausible frame into a run of mutually consistent ones; True once the servo is to be believed."""
    value = frame.velocity_rad_s if h.wheel else frame.position_rad
    if h.candidate is not None and (h.wheel or abs(value - h.candidate[0]) <= _step_limit(h, now_s - h.candidate[1])):
        h.implausible_run += 1
    else:
        h.implausible_run = 1
    h.candidate = (value, now_s)
    return h.implausible_run >= RESYNC_FRAMES and not suspect(h, now_s)  # and no sign of a second source


def out_of_range(h: JointHealth, frame: proto.JointStateFrame | proto.WheelStateFrame) -> bool:
    """A position no servo of this joint can report (beyond its limits), or a wheel speed it cannot reach."""
    if h.wheel:
        return abs(frame.velocity_rad_s) > JUMP_SLACK * h.max_velocity_rad_s
    return not h.lower_rad - RANGE_MARGIN_RAD <= frame.position_rad <= h.upper_rad + RANGE_MARGIN_RAD


def implausible(h: JointHealth, frame: proto.JointStateFrame | proto.WheelStateFrame, now_s: float) -> bool:
    """A reported position (velocity, for a wheel) the servo cannot have reached since its last frame."""
    if h.wheel:
        return abs(frame.velocity_rad_s) > JUMP_SLACK * h.max_velocity_rad_s
    if h.position_rad is None or h.last_state_s is None:
        return False
    return abs(frame.position_rad - h.position_rad) > _step_limit(h, now_s - h.last_state_s)


class EventLimiter:
    """At most one event per kind per ``period_s``; occurrences in between are counted into the next one.

    Each event's detail carries ``count`` (occurrences since the last event of its kind) and
    ``total``; a ``joints`` list is merged over the occurrences. ``flush`` sends what is pending.
    """

    def __init__(self, emit: Emit | None, period_s: float = 1.0, clock: Callable[[], float] = time.monotonic) -> None:
        self._emit, self.period_s, self._clock = emit, period_s, clock
        self._lock = threading.Lock()
        #: Per slot, (kind, key): the last event's time, the occurrences pending and their count.
        self._last: dict[tuple[str, object], float] = {}
        self._pending: dict[tuple[str, object], dict] = {}
        self._count: dict[tuple[str, object], int] = {}
        self.totals: dict[str, int] = {}

    def __call__(self, kind: str, *, key: object = None, **detail: object) -> None:
        """One occurrence; ``key`` limits it apart from the kind's others (an EMCY code: a fault's code is
        never merged into a burst of heartbeat-lost EMCYs)."""
        now = self._clock()
        slot = (kind, key)
        with self._lock:
            self.totals[kind] = self.totals.get(kind, 0) + 1
            self._count[slot] = self._count.get(slot, 0) + 1
            merged = self._pending.get(slot, {})
            joints = sorted(set(merged.get("joints", [])) | set(detail.get("joints", [])))  # type: ignore[arg-type]
            self._pending[slot] = dict(detail, **({"joints": joints} if joints else {}))
            out = self._take(slot, now)
        if out:
            self._send(kind, out)

    def flush(self) -> None:
        """Send every pending event whose period has passed."""
        now = self._clock()
        with self._lock:
            ready = [(k, self._take(k, now)) for k in list(self._pending)]
        for slot, out in ready:
            if out:
                self._send(slot[0], out)

    def _take(self, slot: tuple[str, object], now: float) -> dict | None:
        last = self._last.get(slot)
        if slot not in self._pending or (last is not None and now - last < self.period_s):
            return None
        self._last[slot] = now
        detail = self._pending.pop(slot)
        detail.update(count=self._count.pop(slot, 0), total=self.totals[slot[0]])
        return detail

    def _send(self, kind: str, detail: dict) -> None:
        log.warning("event %s %s", kind, detail)
        if self._emit is None:
            return
        try:
            self._emit(kind, **detail)
        except Exception:  # a failing publisher must not break the CAN edge
            log.exception("emitting event %s failed", kind)
