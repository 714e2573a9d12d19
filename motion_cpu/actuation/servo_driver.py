"""The servo side of the motion CPU: stream commands through the trajectory generator, watch a hostile bus.

Every command goes source -> ``JointLimiter.step`` -> clamp -> a protocol link, which puts it
on the wire: :class:`~motion_cpu.actuation.hubot_link.HubotLink` (JointCommand/WheelCommand
with this process's controller session) or, with ``can.protocol = cia402``, the joints'
:class:`~motion_cpu.actuation.cia402_joints.Cia402Joints` (CiA 402 drives; the wheels stay on
the Hubot link). NaN is rejected (the last good target stays). A foreign controller frame is
counted, raised as an event and latches the e-stop on every servo (an attack: only the
operator releases it); a forged state puts the driver in a safe hold (the measured pose).
Both are decided by :class:`~motion_cpu.actuation.safety.Safety`. After any pause the
limiter restarts from the measured pose, so nothing jumps. See docs/can.md.
"""
from __future__ import annotations

import logging
import math
import secrets
import threading
import time
from typing import Callable, Mapping

import can
import numpy as np

from common.can.io import FixedRateLoop, Receiver, Sender
from common.config.cia402 import Cia402Config
from common.config.network import CanConfig
from common.joints import ALL_SERVOS, BY_ANY_NAME, BY_NAME, JOINTS, NEUTRAL_POSE_RAD, WHEELS
from common.ratelimit import RateLimitedLog
from motion_cpu.actuation import bus_watch as bw
from motion_cpu.actuation.bus_watch import EventLimiter, JointHealth
from motion_cpu.actuation.cia402_joints import Cia402Joints
from motion_cpu.actuation.hubot_link import HubotLink
from motion_cpu.actuation.limiter import JointLimiter
from motion_cpu.actuation.safety import BUS, OPERATOR, Safety

log = logging.getLogger(__name__)

#: A trajectory source: given monotonic time (s), the wanted value of each joint (rad) and wheel (rad/s).
TrajectorySource = Callable[[float], Mapping[str, float]]

__all__ = ["JointHealth", "ServoDriver", "TrajectorySource"]


#: Ticks the command loop's timing statistics cover (10 s at 100 Hz).
LOOP_STATS_TICKS = 1000


class ServoDriver:
    """Streams commands at ``command_rate_hz`` from a trajectory source; reads the servos back; guards the bus."""

    def __init__(self, bus: can.BusABC, cfg: CanConfig, source: TrajectorySource, *,
                 emit: bw.Emit | None = None, session: int | None = None,
                 clock: Callable[[], float] = time.monotonic, safety: Safety | None = None,
                 cia402: Cia402Config | None = None) -> None:
        self.bus, self.cfg = bus, cfg
        self.clock = clock
        self._source = source
        #: This process's controller session: random per start, never 0 (docs/can.md).
        self.session = session if session is not None else secrets.randbelow(0xFFFF) + 1
        self.period_s = 1.0 / cfg.command_rate_hz
        self.watchdog_s = cfg.watchdog_timeout_ms / 1000.0
        self.heartbeat_timeout_s = cfg.heartbeat_timeout_ms / 1000.0
        self.events = EventLimiter(emit, clock=clock)
        self._lock = threading.Lock()
        #: Held for a whole command cycle (and by a release), never by an engage.
        self._cycle_lock = threading.Lock()
        self.health = {j.node_id: bw.new_health(j) for j in ALL_SERVOS}
        self._limiters = {j.node_id: JointLimiter([j], self.period_s) for j in ALL_SERVOS}
        for j in JOINTS:
            self._limiters[j.node_id].reset({j.name: NEUTRAL_POSE_RAD[j.name]})
        self.targets: dict[str, float] = {j.name: NEUTRAL_POSE_RAD[j.name] for j in JOINTS} | {w.name: 0.0 for w in WHEELS}
        self.sent = dict(self.targets)
        #: The e-stop latch and the safe hold live there; this driver only sends what they decide.
        self.safety = safety or Safety(clock=clock, emit=emit)
        self.safety.attach(self._send_engage, self._send_release)
        self._reseed_all = False
        self._reseed_nodes: set[int] = set()
        self.foreign_frames: dict[str, int] = {"JointCommand": 0, "WheelCommand": 0, "EStop": 0}
        self.rejected_targets = 0
        self.source_errors = 0
        self.cycle_errors = 0
        self.reseeds = 0
        self.cycles = 0
        self.last_cycle_s: float | None = None
        #: The command loop's recent tick gaps and lateness (s), for the state's ``command_loop``: fixed rings
        #: (allocated once, so a long run or a flood grows nothing).
        self._gaps = np.full(LOOP_STATS_TICKS, np.nan)
        self._lateness = np.full(LOOP_STATS_TICKS, np.nan)
        self._ticks = 0
        self._loop: FixedRateLoop | None = None
        self._last_ok_send_s: float | None = None
        self._rlog = RateLimitedLog(log)
        self._tx = Sender(bus, "servo-tx")
        #: The Hubot protocol's frames: every node's, or (with CiA 402 drives) the wheels' and the EStop.
        self.hubot = HubotLink(self._tx, self.session, self.health, self._lock, self.safety, self.events,
                               heartbeat_timeout_s=self.heartbeat_timeout_s,
                               estop_repeat_s=1.0 / cfg.heartbeat_rate_hz, reseed=self._request_reseed_locked,
                               on_foreign=self._foreign_frame, clock=clock)
        self._stop = threading.Event()
        self._rx: Receiver | None = None
        self._tx_thread = threading.Thread(target=self._tx_loop, name="servo-tx", daemon=True)
        #: The joints' CiA 402 drives (``can.protocol = cia402``); None: every node speaks the Hubot protocol.
        self.drives: Cia402Joints | None = None
        if cfg.protocol == "cia402":
            self.drives = Cia402Joints(bus, cia402 or Cia402Config(), cfg.command_rate_hz, self.safety,
                                       self.events, lambda kind, reason: self._foreign_frame(kind, reason, {}, True))

    # -- lifecycle ------------------------------------------------------------------------------
    def start(self) -> "ServoDriver":
        self._rx = Receiver(self.bus, self.handle, "servo-rx")
        if self.drives is not None:
            self.drives.start()
        self._tx_thread.start()
        return self

    def close(self) -> None:
        """Stop both threads (joined with a deadline); the servos then hold on their watchdogs."""
        self._stop.set()
        if self._tx_thread.is_alive():
            self._tx_thread.join(timeout=2.0)
        if self.drives is not None:
            self.drives.close()
        if self._rx is not None:
            self._rx.stop()

    @property
    def running(self) -> bool:
        """The command thread is alive (it may be idle under e-stop)."""
        return self._tx_thread.is_alive()

    @property
    def estop(self) -> bool:
        return self.safety.latched

    @property
    def estop_source(self) -> str | None:
        """Who latched the e-stop: ``operator``, ``bus`` (another node's latch, mirrored) or ``attack``."""
        return self.safety.source

    @property
    def hold_reason(self) -> str | None:
        """Why the driver holds the measured pose instead of following the source (None: it follows)."""
        return self.safety.hold_reason

    @property
    def send_errors(self) -> int:
        return self._tx.errors

    @property
    def rejected_frames(self) -> int:
        """Frames the Hubot protocol could not decode (the CiA 402 master counts its own)."""
        return self.hubot.rejected_frames

    @property
    def forged_states(self) -> int:
        return self.hubot.forged_states

    @property
    def implausible_states(self) -> int:
        return self.hubot.implausible_states

    @property
    def safe_hold(self) -> bool:
        """True while the driver holds the measured pose (after forged frames) until the safety clears it."""
        return self.safety.holding

    def clear_safe_hold(self) -> None:
        """Follow the source again, from where the limiter is."""
        self.safety.clear_hold()

    # -- e-stop ---------------------------------------------------------------------------------
    def engage_estop(self) -> None:
        """The operator's e-stop: the latch closes the send gate and the EStop frame goes out first."""
        self.safety.engage(OPERATOR)

    def release_estop(self) -> tuple[bool, str]:
        """The operator's release (refused while an attacker is on the bus): (done, why)."""
        return self.safety.release()

    def _send_engage(self) -> None:
        """The stop on the wire (the safety has closed the gate already: no command frame follows it).

        CiA 402 drives get their quick stop first (controlwords and a SYNC), then the Hubot EStop for the wheels.
        """
        if self.drives is not None:
            self.drives.quick_stop()
        self.hubot.quick_stop()

    def _send_release(self, unlatch: Callable[[], None]) -> None:
        """Release the latch with this session; the limiter restarts at rest at the measured pose.

        The servos stay where they are until the source asks for something else (the
        coordinator holds the measured pose until it restarts a behaviour).
        """
        with self._cycle_lock:
            with self._lock:
                self._reseed_everything_locked()
            self.hubot.release()
            if self.drives is not None:
                self.drives.release()  # fault reset and re-enable at the measured position
            unlatch()
            self._last_ok_send_s = None
        log.warning("e-stop released: the limiter restarts from the measured pose")

    # -- the command path -----------------------------------------------------------------------
    def _tx_loop(self) -> None:
        # A late tick never runs the missed ones back to back: each tick steps the limiter one period, so a
        # burst of them would send the servos more motion than the joints may make in that time.
        loop = self._loop = FixedRateLoop(self.cfg.command_rate_hz, self._stop, max_lag_s=self.period_s,
                                          clock=self.clock)
        for now in loop:
            try:
                self.step(now, loop.gap_s, loop.scheduled_s)
            except Exception:  # a bug here must not end the stream silently: the servos would just hold
                self.cycle_errors += 1
                if self.cycle_errors in (1, 10, 100) or self.cycle_errors % 1000 == 0:
                    log.exception("command cycle failed (%d so far)", self.cycle_errors)

    def step(self, now_s: float, gap_s: float = 0.0, scheduled_s: float | None = None) -> None:
        """One command cycle at ``now_s``, ``gap_s`` after the previous one (the tx thread's body).

        The trajectory source is sampled at ``scheduled_s``, the tick's place on the loop's fixed
        schedule (default ``now_s``): the limiter steps one period per cycle, so its targets must be
        one period apart too, however late the thread got to run.
        """
        self.last_cycle_s = now_s  # progress of the loop itself, e-stop or not (the watchdog feed)
        sample_s = now_s if scheduled_s is None else scheduled_s
        slot = self._ticks % LOOP_STATS_TICKS
        self._gaps[slot] = gap_s if gap_s > 0.0 else np.nan
        self._lateness[slot] = max(0.0, now_s - sample_s)
        self._ticks += 1
        with self._cycle_lock:
            self._cycle(now_s, gap_s, sample_s)
        self.events.flush()

    def _cycle(self, now_s: float, gap_s: float, sample_s: float) -> None:
        """One command cycle: liveness, re-seeding, source (at ``sample_s``), limiter, clamp, one frame per node."""
        if self.drives is not None:
            with self._lock:
                self.drives.refresh(self.health)
        self._liveness(now_s)
        self.safety.tick(now_s)
        if self.safety.latched:
            self._last_ok_send_s = None
            if self.drives is not None:
                self.drives.idle(now_s)
            self.hubot.idle(now_s)
            return
        silent_s = 0.0 if self._last_ok_send_s is None else now_s - self._last_ok_send_s
        if gap_s > self.watchdog_s or silent_s > self.watchdog_s:
            # A pause longer than the watchdog (SIGSTOP, a stalled host, a bus outage): the servos held.
            self.events("stream_paused", gap_ms=round(max(gap_s, silent_s) * 1000, 1))
            with self._lock:
                self._reseed_everything_locked()
        with self._lock:
            self._apply_reseeds_locked()
            holding = self.safety.holding
        wanted = {} if holding else self._wanted(sample_s)
        attempted = sent = 0
        drive_targets: dict[str, float] = {}
        hubot_targets: dict[str, float] = {}
        for j in ALL_SERVOS:
            h = self.health[j.node_id]
            if not self._streamable(h):
                h.streaming = False
                continue
            if not h.streaming:  # first command since it (re)appeared: start from where it is
                with self._lock:
                    self._reseed_nodes.add(j.node_id)
                    self._apply_reseeds_locked()
                h.streaming = True
            attempted += 1
            value = self._limiters[j.node_id].step(wanted)[j.name]
            if not math.isfinite(value):
                self.rejected_targets += 1
                self._rlog.warning("limiter", "limiter gave %s=%r; keeping the last command", j.name, value)
                value = self.sent[j.name]
            if self.drives is not None and not h.wheel:
                drive_targets[j.name] = j.clamp(value)  # sent below, as RPDOs before this period's SYNC
                continue
            hubot_targets[j.name] = (max(-j.max_velocity_rad_s, min(j.max_velocity_rad_s, value)) if h.wheel
                                     else j.clamp(value))
        if hubot_targets:  # one write for the cycle where the bus batches (the bridge); the latch is checked under its lock
            for name in self.hubot.command(hubot_targets, allow=self._commands_allowed):
                self.sent[name] = hubot_targets[name]
                sent += 1
        if self.drives is not None:
            taken = self.drives.command(drive_targets if self._commands_allowed() else {}, now_s)
            if taken:
                self.sent.update(drive_targets)
                sent += taken
        if sent:
            self._last_ok_send_s = now_s
        elif not attempted:
            self._last_ok_send_s = None  # nobody to stream to is not an outage
        self.cycles += 1

    def _commands_allowed(self) -> bool:
        return not self.safety.latched

    def _streamable(self, h: JointHealth) -> bool:
        """Stream only to a live servo whose pose we know, and not to one latched in e-stop.

        A (re)start also needs a run of consistent state frames, so a flood of forged states
        cannot choose the pose the limiter starts from.
        """
        if self.drives is not None and not h.wheel:  # a drive streams once it reports Operation Enabled
            return h.alive_flag and h.position_rad is not None and h.drive_enabled
        return (h.alive_flag and (h.wheel or h.position_rad is not None) and not h.estop_latched
                and (h.streaming or bw.trusted(h)))

    def _wanted(self, now_s: float) -> dict[str, float]:
        """The source's wanted values, finite and known joints only; the rest keep their last good value."""
        try:
            wanted = self._source(now_s)
        except Exception:  # a behaviour bug must not stop the stream: keep the last targets
            self.source_errors += 1
            if self.source_errors in (1, 10, 100) or self.source_errors % 1000 == 0:
                log.exception("trajectory source failed (%d so far); holding the last targets", self.source_errors)
            wanted = {}
        for name, value in wanted.items():
            if name not in BY_ANY_NAME or isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                self.rejected_targets += 1
                self._rlog.warning("target", "rejected target %s=%r (unknown joint or not finite)", name, value)
                continue
            self.targets[name] = float(value)
        return dict(self.targets)

    # -- re-seeding: start the limiter from the measured pose -----------------------------------
    def _request_reseed_locked(self, node_id: int | None) -> None:
        """A link's word (under the lock): restart this node's limiter (None: every node's) at the next cycle."""
        if node_id is None:
            self._reseed_all = True
        else:
            self._reseed_nodes.add(node_id)

    def _reseed_everything_locked(self) -> None:
        self._reseed_all = True
        self._apply_reseeds_locked()

    def _apply_reseeds_locked(self) -> None:
        nodes = set(self.health) if self._reseed_all else self._reseed_nodes
        for nid in nodes:
            h = self.health[nid]
            if h.wheel:
                self._limiters[nid].reset({})
                self.targets[h.name] = 0.0
            elif h.position_rad is not None:
                start = h.hold_rad if h.hold_rad is not None else h.position_rad
                self._limiters[nid].reset({h.name: start})
                self.targets[h.name] = start
        if nodes:
            self.reseeds += 1
        self._reseed_all = False
        self._reseed_nodes = set()

    def _liveness(self, now_s: float) -> None:
        """Servo loss (no heartbeat within the timeout) and return are events; a returning servo is re-seeded."""
        lost, back = [], []
        with self._lock:
            for nid, h in self.health.items():
                alive = h.alive(now_s, self.heartbeat_timeout_s)
                if alive and not h.alive_flag:
                    (back if h.ever_alive else []).append(h.name)
                    h.ever_alive = True
                elif h.alive_flag and not alive:
                    lost.append(h.name)
                    h.forget()
                h.alive_flag = alive
        if lost:
            self.events("servo_lost", joints=lost, reason="no heartbeat")
        if back:
            self.events("servo_back", joints=back)

    # -- the feedback path ------------------------------------------------------------------------
    def handle(self, msg: can.Message, now_s: float) -> None:
        """Take one frame from the bus to the link whose ID it is: health, or a foreign or forged frame."""
        if self.drives is not None and self.drives.owns(msg.arbitration_id):
            self.drives.handle(msg, now_s)
        else:
            self.hubot.handle(msg, now_s)

    def _foreign_frame(self, kind: str, reason: str, detail: dict, attack: bool) -> None:
        """A controller frame this process did not send, on either protocol: counted, an event, and the latch.

        An attack latches the e-stop for the operator to release; another node's EStop engage is mirrored.
        """
        if attack:
            self.safety.attack(f"foreign {kind}", reason)
        else:
            self.safety.engage(BUS, reason)
        with self._lock:
            self.foreign_frames[kind] = self.foreign_frames.get(kind, 0) + 1
            counts = dict(self.foreign_frames)
        self.events("foreign_frame", frame=kind, foreign_frames=counts, **detail)

    # -- reports ----------------------------------------------------------------------------------
    def measured(self) -> dict[str, float | None]:
        """Last reported position of each joint (None before its first JointState)."""
        with self._lock:
            return {j.name: self.health[j.node_id].position_rad for j in JOINTS}

    def head_pose(self, now_s: float) -> tuple[float, float, float] | None:
        """(pan, tilt, age of the older state in s) from the head servos' last states; None before both reported."""
        with self._lock:
            pan, tilt = (self.health[BY_NAME[n].node_id] for n in ("head_pan", "head_tilt"))
            if pan.position_rad is None or tilt.position_rad is None or pan.last_state_s is None \
                    or tilt.last_state_s is None:
                return None
            return pan.position_rad, tilt.position_rad, max(0.0, now_s - min(pan.last_state_s, tilt.last_state_s))

    def time_to_reach(self, goal: Mapping[str, float]) -> float:
        """Time (s) the command stream needs to bring these joints to rest at ``goal`` from where it is now
        (:meth:`JointLimiter.time_to_reach`, joint by joint; the longest)."""
        longest = 0.0
        for name, value in goal.items():
            joint = BY_NAME.get(name)
            if joint is not None:
                longest = max(longest, self._limiters[joint.node_id].time_to_reach({name: value}))
        return longest

    def wheel_velocities(self) -> dict[str, float | None]:
        """Last reported velocity of each wheel (rad/s; None before its first state)."""
        with self._lock:
            return {w.name: self.health[w.node_id].velocity_rad_s for w in WHEELS}

    def joints_report(self, now_s: float) -> dict[str, dict]:
        """Per-joint health for hubot/motion/state (the joint servos; wheels in ``wheels_report``)."""
        return self._report(JOINTS, now_s)

    def wheels_report(self, now_s: float) -> dict[str, dict]:
        return self._report(WHEELS, now_s)

    def _report(self, joints, now_s: float) -> dict[str, dict]:
        with self._lock:
            out = {}
            for j in joints:
                h = self.health[j.node_id]
                entry = {"node": j.node_id,
                         "velocity_rad_s": None if h.velocity_rad_s is None else round(h.velocity_rad_s, 3),
                         "holding": h.watchdog_hold, "estop": h.estop_latched, "clamped": h.clamped,
                         "alive": h.alive(now_s, self.heartbeat_timeout_s), "heartbeat": h.heartbeat_state}
                if h.drive_state is not None or (self.drives is not None and not h.wheel):
                    entry["drive_state"], entry["last_emcy"] = h.drive_state, h.last_emcy
                if h.wheel:
                    entry["target_rad_s"] = round(self.sent[j.name], 4)
                else:
                    entry["position_rad"] = None if h.position_rad is None else round(h.position_rad, 4)
                    entry["target_rad"] = round(self.sent[j.name], 4)
                out[j.name] = entry
            return out

    def bus_report(self) -> dict[str, object]:
        """The CAN edge at a glance: session, e-stop, safe hold, foreign and forged frames, errors."""
        with self._lock:
            return {"session": f"{self.session:04x}", "estop": self.safety.latched, "estop_source": self.estop_source,
                    "safe_hold": self.safety.holding, "hold_reason": self.hold_reason,
                    "foreign_frames": dict(self.foreign_frames), "forged_states": self.forged_states,
                    "implausible_states": self.implausible_states, "rejected_frames": self.rejected_frames,
                    "rejected_targets": self.rejected_targets, "send_errors": self._tx.errors,
                    "reseeds": self.reseeds, "lost": sorted(h.name for h in self.health.values()
                                                            if h.ever_alive and not h.alive_flag),
                    "command_loop": self.loop_report(), "protocol": self.cfg.protocol,
                    **({"cia402": self.drives.report()} if self.drives is not None else {})}

    def loop_report(self) -> dict[str, float | int | None]:
        """The command loop's timing over its last ``LOOP_STATS_TICKS`` ticks (ms): tick gaps and lateness."""
        gaps, late = np.sort(self._gaps[np.isfinite(self._gaps)]), np.sort(self._lateness[np.isfinite(self._lateness)])

        def q(xs: np.ndarray, f: float) -> float | None:
            return None if not len(xs) else round(1000.0 * float(xs[min(len(xs) - 1, int(f * len(xs)))]), 2)
        return {"period_ms": round(1000.0 * self.period_s, 2), "gap_ms_p50": q(gaps, 0.5), "gap_ms_p99": q(gaps, 0.99),
                "gap_ms_max": q(gaps, 1.0), "late_ms_p99": q(late, 0.99), "late_ms_max": q(late, 1.0),
                "overruns": 0 if self._loop is None else self._loop.overruns}
