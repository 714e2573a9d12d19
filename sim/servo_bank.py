"""The sim's joint servos: each joint is a CAN node with a command watchdog and a latched e-stop.

Pure logic with an explicit clock (``now_s`` arguments), so tests drive it without physics.
"""
from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass, field

import can
import numpy as np

from common.can import protocol as proto
from common.errors import CanFrameError
from common.joints import JOINTS, NEUTRAL_POSE_RAD
from common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)


@dataclass
class ServoNode:
    """State of one servo node."""

    node_id: int
    lower_rad: float
    upper_rad: float
    max_velocity_rad_s: float
    target_rad: float
    velocity_limit_rad_s: float
    last_command_s: float | None = None
    watchdog_hold: bool = True  # no command yet: hold where we are
    clamped: bool = False
    #: Time from the last command to the hold, on the servo's own clock (s), at the last trip.
    hold_after_s: float | None = None
    commands: int = 0
    state_counter: int = 0
    hb_counter: int = 0


@dataclass
class BankCounters:
    frames: int = 0
    rejected: int = 0
    ignored: int = 0
    commands_during_estop: int = 0
    reasons: dict[str, int] = field(default_factory=dict)


class ServoBank:
    """All servo nodes; ``handle`` takes frames from the bus, ``tick`` runs the watchdogs."""

    def __init__(self, watchdog_timeout_s: float) -> None:
        self.watchdog_timeout_s = watchdog_timeout_s
        self.nodes = {j.node_id: ServoNode(j.node_id, j.lower_rad, j.upper_rad, j.max_velocity_rad_s,
                                           NEUTRAL_POSE_RAD[j.name], j.max_velocity_rad_s) for j in JOINTS}
        self.order = [j.node_id for j in JOINTS]
        self.estop = False
        self.counters = BankCounters()
        self._lock = threading.Lock()
        self._measured = np.array([NEUTRAL_POSE_RAD[j.name] for j in JOINTS])
        self._rlog = RateLimitedLog(log, period_s=5.0)
        #: Nodes whose hold flag changed and want a JointState sent now.
        self.changed: set[int] = set()

    # -- frames in ----------------------------------------------------------------------------
    def handle(self, msg: can.Message, now_s: float) -> None:
        """Apply one received frame; malformed ones are counted and logged (rate-limited)."""
        with self._lock:
            self.counters.frames += 1
            try:
                frame = proto.decode(msg)
            except CanFrameError as err:
                self._reject(str(err).split(":")[0], err)
                return
            if isinstance(frame, proto.EStopFrame):
                self._estop(frame.engage)
            elif isinstance(frame, proto.JointCommandFrame):
                self._command(frame, now_s)
            else:
                self.counters.ignored += 1  # another node's state or heartbeat: valid, not for us

    def _reject(self, reason: str, err: Exception) -> None:
        self.counters.rejected += 1
        self.counters.reasons[reason] = self.counters.reasons.get(reason, 0) + 1
        self._rlog.warning(reason, "rejected CAN frame: %s", err)

    def _estop(self, engage: bool) -> None:
        if engage and not self.estop:
            log.warning("E-STOP engaged: every servo holds until released")
            for i, node in enumerate(self.order):
                self.nodes[node].target_rad = float(self._measured[i])
        elif not engage and self.estop:
            log.warning("E-STOP released: servos hold until fresh commands arrive")
            for node in self.nodes.values():
                node.watchdog_hold, node.last_command_s = True, None
        self.estop = engage
        self.changed.update(self.order)

    def _command(self, frame: proto.JointCommandFrame, now_s: float) -> None:
        node = self.nodes[frame.node_id]
        if self.estop:
            self.counters.commands_during_estop += 1
            return
        if not math.isfinite(frame.position_rad):  # pragma: no cover - an int16 cannot carry NaN
            self._reject("JointCommand", CanFrameError("non-finite position"))
            return
        target = min(max(frame.position_rad, node.lower_rad), node.upper_rad)
        node.clamped = target != frame.position_rad
        node.target_rad = target
        vmax = frame.max_velocity_rad_s
        node.velocity_limit_rad_s = node.max_velocity_rad_s if vmax <= 0 else min(vmax, node.max_velocity_rad_s)
        node.last_command_s = now_s
        node.commands += 1
        if node.watchdog_hold:
            node.watchdog_hold = False
            self.changed.add(node.node_id)

    # -- time ---------------------------------------------------------------------------------
    def tick(self, now_s: float, measured_rad: np.ndarray) -> None:
        """Run the command watchdogs: a servo whose commands stopped holds where it is."""
        with self._lock:
            self._measured = measured_rad.copy()
            for i, nid in enumerate(self.order):
                node = self.nodes[nid]
                if (not node.watchdog_hold and node.last_command_s is not None
                        and now_s - node.last_command_s > self.watchdog_timeout_s):
                    node.watchdog_hold = True
                    node.hold_after_s = now_s - node.last_command_s
                    node.target_rad = float(measured_rad[i])
                    self.changed.add(nid)

    def setpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """Target positions and velocity limits in joint-table order."""
        with self._lock:
            return (np.array([self.nodes[n].target_rad for n in self.order]),
                    np.array([self.nodes[n].velocity_limit_rad_s for n in self.order]))

    # -- frames out ---------------------------------------------------------------------------
    def state_frames(self, positions: np.ndarray, velocities: np.ndarray, only: set[int] | None = None) -> list[can.Message]:
        """JointState frames for every node (or only the given ones)."""
        out = []
        with self._lock:
            for i, nid in enumerate(self.order):
                if only is not None and nid not in only:
                    continue
                node = self.nodes[nid]
                node.state_counter += 1
                out.append(proto.encode_state(nid, float(positions[i]), float(velocities[i]),
                                              watchdog_hold=node.watchdog_hold, estop_latched=self.estop,
                                              clamped=node.clamped, counter=node.state_counter))
        return out

    def take_changed(self) -> set[int]:
        with self._lock:
            changed, self.changed = self.changed, set()
            return changed

    def heartbeat_frames(self) -> list[can.Message]:
        out = []
        with self._lock:
            for nid in self.order:
                node = self.nodes[nid]
                node.hb_counter += 1
                state = (proto.HB_ESTOP if self.estop else
                         proto.HB_WATCHDOG_HOLD if node.watchdog_hold else proto.HB_OPERATIONAL)
                out.append(proto.encode_heartbeat(nid, state, node.hb_counter))
        return out

    def summary(self) -> dict[str, dict]:
        """Per-joint view for hubot/sim/state."""
        with self._lock:
            return {j.name: {"node": j.node_id, "target_rad": round(self.nodes[j.node_id].target_rad, 4),
                             "watchdog_hold": self.nodes[j.node_id].watchdog_hold,
                             "clamped": self.nodes[j.node_id].clamped, "commands": self.nodes[j.node_id].commands,
                             "hold_after_ms": None if self.nodes[j.node_id].hold_after_s is None
                             else round(self.nodes[j.node_id].hold_after_s * 1000, 1)}
                    for j in JOINTS}
