"""The servo side of the motion CPU: stream JointCommand frames, read JointState, track joint health.

The actuator path clamps to the joint table's limits, rejects NaN (the last good target
stays), and returns what it really sent. An engaged e-stop stops the command stream and
repeats the latched EStop frame; servos hold on their own when commands stop.
"""
from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass
from typing import Callable

import can

from common.can import protocol as proto
from common.config.network import CanConfig
from common.errors import CanFrameError
from common.joints import BY_NAME, BY_NODE, JOINTS, NEUTRAL_POSE_RAD
from common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)

#: A trajectory source: given monotonic time (s), the wanted position of each joint by name.
TrajectorySource = Callable[[float], dict[str, float]]


@dataclass
class JointHealth:
    """What the controller knows of one servo from its JointState and Heartbeat frames."""

    node_id: int
    position_rad: float | None = None
    velocity_rad_s: float | None = None
    watchdog_hold: bool = False
    estop_latched: bool = False
    clamped: bool = False
    last_state_s: float | None = None
    last_heartbeat_s: float | None = None
    heartbeat_state: str = "unknown"

    def alive(self, now_s: float, timeout_s: float) -> bool:
        return self.last_heartbeat_s is not None and now_s - self.last_heartbeat_s <= timeout_s


class ServoDriver:
    """Streams commands at ``command_rate_hz`` from a trajectory source; reads the servos back."""

    def __init__(self, bus: can.BusABC, cfg: CanConfig, source: TrajectorySource) -> None:
        self.bus, self.cfg = bus, cfg
        self._source = source
        self._lock = threading.Lock()
        #: Held for a whole command cycle, so an e-stop is never followed by a command of a cycle in flight.
        self._cycle_lock = threading.Lock()
        self.health = {j.node_id: JointHealth(j.node_id) for j in JOINTS}
        self.targets = {j.name: NEUTRAL_POSE_RAD[j.name] for j in JOINTS}
        self.sent = dict(self.targets)
        self.estop = False
        self.rejected_targets = 0
        self.rejected_frames = 0
        self.send_errors = 0
        self.cycles = 0
        self._counter = 0
        self._estop_counter = 0
        self._rlog = RateLimitedLog(log)
        self._stop = threading.Event()
        self._tx = threading.Thread(target=self._tx_loop, name="servo-tx", daemon=True)
        self._rx = threading.Thread(target=self._rx_loop, name="servo-rx", daemon=True)

    def start(self) -> "ServoDriver":
        self._tx.start()
        self._rx.start()
        return self

    def close(self) -> None:
        """Stop both threads (joined with a deadline); the servos then hold on their watchdogs."""
        self._stop.set()
        for t in (self._tx, self._rx):
            if t.is_alive():
                t.join(timeout=2.0)

    # -- e-stop ---------------------------------------------------------------------------------
    def engage_estop(self) -> None:
        """Latch the e-stop: stop streaming commands and tell every servo at once."""
        with self._cycle_lock:
            with self._lock:
                self.estop = True
            self._send_estop(True)

    def release_estop(self) -> None:
        """Release the latch; commands resume from the measured pose."""
        with self._cycle_lock:
            with self._lock:
                self.estop = False
                for j in JOINTS:
                    pos = self.health[j.node_id].position_rad
                    if pos is not None:
                        self.targets[j.name] = pos
            self._send_estop(False)

    def _send_estop(self, engage: bool) -> None:
        self._estop_counter += 1
        self._send(proto.encode_estop(engage, self._estop_counter))

    # -- the command path -------------------------------------------------------------------------
    def safe_targets(self, wanted: dict[str, float]) -> dict[str, float]:
        """Clamp each wanted position to its joint's limits; a NaN or unknown joint is rejected."""
        out = dict(self.targets)
        for name, value in wanted.items():
            joint = BY_NAME.get(name)
            if joint is None or value is None or not math.isfinite(value):
                self.rejected_targets += 1
                self._rlog.warning("target", "rejected target %s=%r (unknown joint or not finite)", name, value)
                continue
            out[name] = joint.clamp(float(value))
        return out

    def _tx_loop(self) -> None:
        period = 1.0 / self.cfg.command_rate_hz
        estop_period = 1.0 / self.cfg.heartbeat_rate_hz
        next_t = time.monotonic()
        last_estop = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            with self._cycle_lock:
                self._cycle(now)
                if self.estop and now - last_estop >= estop_period:
                    self._send_estop(True)  # repeat the latch so a servo that rebooted hears it
                    last_estop = now
            next_t += period
            delay = next_t - time.monotonic()
            if delay < -0.5:
                next_t = time.monotonic()
            self._stop.wait(max(0.0, delay))

    def _cycle(self, now_s: float) -> None:
        """One command cycle: ask the source, clamp, send a JointCommand per joint (none under e-stop)."""
        with self._lock:
            estop, source = self.estop, self._source
        if estop:
            return
        try:
            wanted = source(now_s)
        except Exception:  # a behaviour bug must not stop the stream: keep the last targets
            log.exception("trajectory source failed; holding the last targets")
            wanted = {}
        self.targets = self.safe_targets(wanted)
        self._counter = (self._counter + 1) & 0xFF
        for j in JOINTS:
            self._send(proto.encode_command(j.node_id, self.targets[j.name], j.max_velocity_rad_s, self._counter))
        self.sent = dict(self.targets)
        self.cycles += 1

    def _send(self, msg: can.Message) -> None:
        try:
            self.bus.send(msg)
        except (can.CanError, OSError) as err:
            self.send_errors += 1
            self._rlog.warning("send", "CAN send failed: %s", err)

    # -- the feedback path ------------------------------------------------------------------------
    def _rx_loop(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.bus.recv(timeout=0.1)
            except (can.CanError, OSError) as err:
                self._rlog.warning("recv", "CAN receive failed: %s", err)
                self._stop.wait(0.1)
                continue
            if msg is not None:
                self.handle(msg, time.monotonic())

    def handle(self, msg: can.Message, now_s: float) -> None:
        """Update joint health from one frame; malformed frames are counted."""
        try:
            frame = proto.decode(msg)
        except CanFrameError as err:
            self.rejected_frames += 1
            self._rlog.warning("frame", "rejected CAN frame: %s", err)
            return
        with self._lock:
            if isinstance(frame, proto.JointStateFrame) and frame.node_id in BY_NODE:
                h = self.health[frame.node_id]
                h.position_rad, h.velocity_rad_s = frame.position_rad, frame.velocity_rad_s
                h.watchdog_hold, h.estop_latched, h.clamped = frame.watchdog_hold, frame.estop_latched, frame.clamped
                h.last_state_s = now_s
            elif isinstance(frame, proto.HeartbeatFrame) and frame.node_id in BY_NODE:
                h = self.health[frame.node_id]
                h.last_heartbeat_s = now_s
                h.heartbeat_state = proto.HB_NAMES[frame.state]

    def measured(self) -> dict[str, float | None]:
        """Last reported position of each joint (None before its first JointState)."""
        with self._lock:
            return {j.name: self.health[j.node_id].position_rad for j in JOINTS}

    def joints_report(self, now_s: float) -> dict[str, dict]:
        """Per-joint health for hubot/motion/state."""
        timeout = self.cfg.heartbeat_timeout_ms / 1000.0
        with self._lock:
            out = {}
            for j in JOINTS:
                h = self.health[j.node_id]
                out[j.name] = {
                    "node": j.node_id,
                    "position_rad": None if h.position_rad is None else round(h.position_rad, 4),
                    "velocity_rad_s": None if h.velocity_rad_s is None else round(h.velocity_rad_s, 3),
                    "target_rad": round(self.sent[j.name], 4),
                    "holding": h.watchdog_hold, "estop": h.estop_latched, "clamped": h.clamped,
                    "alive": h.alive(now_s, timeout), "heartbeat": h.heartbeat_state,
                }
            return out
