"""The Hubot protocol's side of :class:`~motion_cpu.actuation.servo_driver.ServoDriver` (``common/can/hubot.dbc``).

The driver keeps its one command loop, limiter and safety; this link carries them over the
Hubot protocol: the limited targets go out as JointCommand/WheelCommand frames with the
controller session, in one batch through the send gate; the e-stop is the EStop frame, repeated
while latched. JointState, WheelState and Heartbeat frames come back into the driver's
``JointHealth`` (judged by ``bus_watch``: counters, plausibility, two sources); a controller frame
this process did not send is an attack, or another node's e-stop. With ``can.protocol =
cia402`` it carries the wheels and the EStop only. The CiA 402 twin is ``cia402_joints.py``;
docs/can.md, "The two protocols in the driver".
"""
from __future__ import annotations

import itertools
import logging
from typing import Callable, Mapping

import can

from common.can import protocol as proto
from common.can.io import Sender
from common.errors import CanFrameError
from common.joints import BY_ANY_NAME
from common.ratelimit import RateLimitedLog
from motion_cpu.actuation import bus_watch as bw
from motion_cpu.actuation.bus_watch import JointHealth
from motion_cpu.actuation.safety import BUS, Safety

log = logging.getLogger(__name__)

FRAME_KIND = {proto.JointCommandFrame: "JointCommand", proto.WheelCommandFrame: "WheelCommand"}
#: Called with the driver's lock held: restart these nodes' limiters from their measured pose (None: every node).
Reseed = Callable[[int | None], None]
#: A controller frame this process did not send: (kind, reason, event detail, attack?); an engage is no attack.
Foreign = Callable[[str, str, dict, bool], None]


class HubotLink:
    """The Hubot protocol's frames of one bus: commands and the EStop out, states and heartbeats into health."""

    def __init__(self, tx: Sender, session: int, health: Mapping[int, JointHealth], lock, safety: Safety,
                 events: Callable[..., None], *, heartbeat_timeout_s: float, estop_repeat_s: float,
                 reseed: Reseed, on_foreign: Foreign, clock: Callable[[], float]) -> None:
        self._tx, self.session, self.health, self._lock = tx, session, health, lock
        self.safety, self.events, self._reseed, self._on_foreign = safety, events, reseed, on_foreign
        self.heartbeat_timeout_s, self.estop_repeat_s, self.clock = heartbeat_timeout_s, estop_repeat_s, clock
        self._counter = 0
        self._estop_counter = itertools.count(1)
        self._last_estop_s = 0.0
        self._released_s: float | None = None
        self.forged_states = 0
        self.implausible_states = 0
        self.rejected_frames = 0
        self._rlog = RateLimitedLog(log)

    # -- the cycle --------------------------------------------------------------------------------
    def command(self, targets: Mapping[str, float], allow: Callable[[], bool]) -> list[str]:
        """This period's frames for the limited, clamped ``targets`` (joints in rad, wheels in rad/s), one batch.

        ``allow`` is asked under the sender's lock (the e-stop's gate); the names whose frames went out.
        """
        self._counter = (self._counter + 1) & 0xFF
        names, batch = [], []
        for name, value in targets.items():
            j = BY_ANY_NAME[name]
            if j.node_id in proto.WHEEL_NODES:
                batch.append(proto.encode_wheel_command(j.node_id, value, self._counter, session=self.session))
            else:
                batch.append(proto.encode_command(j.node_id, value, j.max_velocity_rad_s, self._counter,
                                                  session=self.session))
            names.append(name)
        n = self._tx.send_batch(batch, allow=allow) if batch else 0
        return names[:n]

    def idle(self, now_s: float) -> None:
        """A period under e-stop: the EStop frame again once per heartbeat period, so a servo that rebooted hears it."""
        if now_s - self._last_estop_s >= self.estop_repeat_s:
            self.quick_stop()

    # -- e-stop -----------------------------------------------------------------------------------
    def quick_stop(self) -> None:
        """The EStop engage frame (the safety has closed the gate: no command frame follows it)."""
        self._tx.send(proto.encode_estop(True, next(self._estop_counter), session=self.session))
        self._last_estop_s = self.clock()

    def release(self) -> None:
        """The EStop release with this session; a latch reported for a heartbeat timeout after it is not mirrored."""
        self._released_s = self.clock()
        self._tx.send(proto.encode_estop(False, next(self._estop_counter), session=self.session))

    # -- the feedback path ------------------------------------------------------------------------
    def handle(self, msg: can.Message, now_s: float) -> None:
        """Take one frame from the bus: update health, or flag a foreign or forged frame."""
        try:
            frame = proto.decode(msg)
        except CanFrameError as err:
            self.rejected_frames += 1
            self._rlog.warning("frame", "rejected CAN frame: %s", err)
            return
        if isinstance(frame, proto.CONTROLLER_FRAMES):
            self._foreign(frame)
        elif isinstance(frame, proto.HeartbeatFrame):
            self._heartbeat(frame, now_s)
        else:
            self._state(frame, now_s)

    def _enter_safe_hold_locked(self, reason: str) -> None:
        if self.safety.forged("forged_state", reason):
            self._reseed(None)  # stop where the servos are, not where the stream was going

    def _foreign(self, frame: proto.Frame) -> None:
        """A controller frame this process did not send (it never receives its own).

        Another node's EStop engage is mirrored (anyone may stop the robot); a foreign release or
        command is an attack: the e-stop latches on every servo at once, the operator releases it.
        """
        if isinstance(frame, proto.EStopFrame):
            kind, detail = "EStop", {"engage": frame.engage, "session": frame.session}
        else:
            kind = FRAME_KIND[type(frame)]
            detail = {"joints": [proto.BUS_NODES[frame.node_id].name], "session": frame.session}
        engage = isinstance(frame, proto.EStopFrame) and frame.engage
        reason = "EStop frame from another node" if engage else f"foreign {kind} on the bus"
        self._on_foreign(kind, reason, detail, not engage)

    def _heartbeat(self, frame: proto.HeartbeatFrame, now_s: float) -> None:
        with self._lock:
            h = self.health[frame.node_id]
            forged = h.alive_flag and bw.sequence_break(h, frame.counter, h.hb_counter, now_s)
            h.hb_counter = frame.counter
            h.last_heartbeat_s = now_s
            h.heartbeat_state = proto.HB_NAMES[frame.state]
            if forged:
                self.forged_states += 1
                self._enter_safe_hold_locked("forged_frames")
        if forged:
            self.events("forged_state", joints=[h.name], reason="heartbeat counter breaks: two sources")

    def _state(self, frame: proto.JointStateFrame | proto.WheelStateFrame, now_s: float) -> None:
        reason, take, mirror = None, True, False
        with self._lock:
            h = self.health[frame.node_id]
            last_counter, h.state_counter = h.state_counter, frame.counter
            follows = bw.follow_run(h, frame, last_counter, now_s)
            if bw.out_of_range(h, frame):
                self.implausible_states += 1
                take, reason = False, "outside the joint's range"
            elif not h.streaming:
                # Not commanded (booting, lost, returning): only a run of frames that follow each other counts,
                # and the stream (re)starts from its last one.
                take = follows and bw.trusted(h)
            else:
                if bw.sequence_break(h, frame.counter, last_counter, now_s):
                    reason = "state counter breaks: two sources"
                if bw.implausible(h, frame, now_s):
                    self.implausible_states += 1
                    if bw.resync_run(h, frame, now_s):
                        self._reseed(frame.node_id)  # the servo really is there: take it, restart there
                    else:
                        take, reason = False, reason or "implausible jump"
                if take and bw.suspect(h, now_s):
                    take = False  # two sources interleave: whose frame this is nobody can tell; the pose stays
            if reason is not None:
                self.forged_states += 1
                self._enter_safe_hold_locked("forged_frames")
            if take:
                h.implausible_run, h.candidate = 0, None
                if frame.watchdog_hold and not h.watchdog_hold:
                    self._reseed(frame.node_id)  # it held on its watchdog: restart from where it is
                if not h.wheel:
                    h.position_rad = frame.position_rad
                h.velocity_rad_s = frame.velocity_rad_s
                h.watchdog_hold, h.estop_latched, h.clamped = frame.watchdog_hold, frame.estop_latched, frame.clamped
                h.last_state_s = now_s
                mirror = (frame.estop_latched and not self.safety.latched
                          and (self._released_s is None or now_s - self._released_s > self.heartbeat_timeout_s))
        if reason is not None:
            self.events("forged_state", joints=[h.name], reason=reason)
        if mirror:
            # Latched by another node: stop streaming at once and keep the latch ours until released.
            self.safety.engage(BUS, f"{h.name} reports an e-stop latched elsewhere")
            self.events("estop_latched_elsewhere", joints=[h.name])
