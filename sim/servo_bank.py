"""The sim's servos: each joint and wheel is a CAN node with a command watchdog and a latched e-stop.

The bank obeys one controller session at a time (docs/can.md, "Controller session"). Pure
logic with an explicit clock (``now_s`` arguments), so tests drive it without physics.
"""
from __future__ import annotations

import logging
import re
import threading
from dataclasses import dataclass, field

import can
import numpy as np

from common.can import protocol as proto
from common.errors import CanFrameError
from common.joints import JOINTS, NEUTRAL_POSE_RAD, WHEELS
from common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)

#: A controller session silent this long is gone (s): only then may a new session take an idle bank or
#: release a latch. Longer than any stall of a live controller; shorter than a controller's restart.
SESSION_TIMEOUT_S = 2.0


@dataclass
class ServoNode:
    """State of one servo node: a position joint, or a wheel (``target`` is then a velocity, rad/s)."""

    node_id: int
    name: str
    wheel: bool
    lower: float
    upper: float
    max_velocity_rad_s: float
    target: float
    velocity_limit_rad_s: float
    last_command_s: float | None = None
    watchdog_hold: bool = True  # no command yet: hold where we are (a wheel: stand still)
    clamped: bool = False
    #: Time from the last command to the hold, on the servo's own clock (s), at the last trip.
    hold_after_s: float | None = None
    commands: int = 0
    state_counter: int = 0
    hb_counter: int = 0


@dataclass
class BankCounters:
    frames: int = 0
    #: Malformed frames (the DBC refuses them).
    rejected: int = 0
    #: Well-formed frames refused by the session rules.
    refused: int = 0
    ignored: int = 0
    commands_during_estop: int = 0
    sessions_adopted: int = 0
    reasons: dict[str, int] = field(default_factory=dict)


class ServoBank:
    """All servo nodes; ``handle`` takes frames from the bus, ``tick`` runs the watchdogs."""

    def __init__(self, watchdog_timeout_s: float, session_timeout_s: float = SESSION_TIMEOUT_S,
                 wheels_only: bool = False) -> None:
        """``wheels_only``: the joints are CiA 402 drives elsewhere (``sim/cia402_drive.py``); only the wheels
        speak the Hubot protocol, send states and heartbeats here."""
        self.watchdog_timeout_s = watchdog_timeout_s
        self.wheels_only = wheels_only
        self.session_timeout_s = session_timeout_s
        self.nodes: dict[int, ServoNode] = {}
        for j in JOINTS:
            self.nodes[j.node_id] = ServoNode(j.node_id, j.name, False, j.lower_rad, j.upper_rad, j.max_velocity_rad_s,
                                              NEUTRAL_POSE_RAD[j.name], j.max_velocity_rad_s)
        for w in WHEELS:
            self.nodes[w.node_id] = ServoNode(w.node_id, w.name, True, -w.max_velocity_rad_s, w.max_velocity_rad_s,
                                              w.max_velocity_rad_s, 0.0, w.max_velocity_rad_s)
        self.order = [j.node_id for j in JOINTS]
        self.wheel_order = [w.node_id for w in WHEELS]
        self.estop = False
        #: The controller session obeyed now (None: none yet).
        self.session: int | None = None
        self._session_seen_s: float | None = None
        self.counters = BankCounters()
        self._lock = threading.Lock()
        self._measured = np.array([NEUTRAL_POSE_RAD[j.name] for j in JOINTS])
        self._rlog = RateLimitedLog(log, period_s=5.0)
        #: Nodes whose hold flag changed and want a state frame sent now.
        self.changed: set[int] = set()

    # -- frames in ----------------------------------------------------------------------------
    def handle(self, msg: can.Message, now_s: float) -> None:
        """Apply one received frame; malformed or refused ones are counted and logged (rate-limited)."""
        with self._lock:
            self.counters.frames += 1
            try:
                frame = proto.decode(msg)
            except CanFrameError as err:
                # The reason without the frame ID, so a flood of random IDs keeps the table small.
                self._count(re.sub(r" ?0x[0-9A-Fa-f]+", "", str(err).split(":")[0]), err, refused=False)
                return
            if isinstance(frame, proto.EStopFrame):
                self._estop(frame, now_s)
            elif isinstance(frame, (proto.JointCommandFrame, proto.WheelCommandFrame)):
                self._command(frame, now_s)
            else:
                self.counters.ignored += 1  # another node's state or heartbeat: valid, not for us

    def _count(self, reason: str, err: Exception | str, refused: bool) -> None:
        if refused:
            self.counters.refused += 1
        else:
            self.counters.rejected += 1
        self.counters.reasons[reason] = self.counters.reasons.get(reason, 0) + 1
        self._rlog.warning(reason, "%s CAN frame: %s", "refused" if refused else "rejected", err)

    def _idle(self) -> bool:
        """Nobody commands the bank: every node holds on its watchdog (or just booted) and no latch is set."""
        return not self.estop and all(n.watchdog_hold for n in self.nodes.values())

    def _session_ok(self, session: int, now_s: float, adopt: bool, what: str) -> bool:
        """The session rules: obey the current session; adopt another only when ``adopt`` allows it."""
        if session == proto.NO_SESSION:
            self._count(f"session 0 ({what})", f"{what} without a session", refused=True)
            return False
        if session == self.session:
            self._session_seen_s = now_s
            return True
        if adopt:
            if self.session is not None:
                log.warning("controller session %04x replaces %04x (%s)", session, self.session, what)
            self.session, self._session_seen_s = session, now_s
            self.counters.sessions_adopted += 1
            return True
        self._count(f"wrong session ({what})", f"{what} from session {session:04x}, obeying "
                    f"{'none' if self.session is None else f'{self.session:04x}'}", refused=True)
        return False

    def _orphaned(self, now_s: float) -> bool:
        """The obeyed session has been silent for the session timeout (its controller is gone)."""
        return self._session_seen_s is None or now_s - self._session_seen_s > self.session_timeout_s

    def _estop(self, frame: proto.EStopFrame, now_s: float) -> None:
        if frame.engage:
            # An e-stop is never refused, whoever sends it; only the obeyed session keeps the latch alive.
            if frame.session == self.session:
                self._session_seen_s = now_s
            if not self.estop:
                log.warning("E-STOP engaged (session %04x): every servo holds until released", frame.session)
                for i, nid in enumerate(self.order):
                    self.nodes[nid].target = float(self._measured[i])
                for nid in self.wheel_order:
                    self.nodes[nid].target = 0.0
                self.estop = True
                self.changed.update(self.nodes)
            return
        if not self._session_ok(frame.session, now_s, adopt=self.estop and self._orphaned(now_s), what="EStop release"):
            return
        if self.estop:
            log.warning("E-STOP released: servos hold until fresh commands arrive")
            for node in self.nodes.values():
                node.watchdog_hold, node.last_command_s = True, None
            self.estop = False
            self.changed.update(self.nodes)

    def _command(self, frame: proto.JointCommandFrame | proto.WheelCommandFrame, now_s: float) -> None:
        kind = "WheelCommand" if isinstance(frame, proto.WheelCommandFrame) else "JointCommand"
        if not self._session_ok(frame.session, now_s, adopt=self._idle() and self._orphaned(now_s), what=kind):
            return
        node = self.nodes[frame.node_id]
        if self.estop:
            self.counters.commands_during_estop += 1
            return
        if isinstance(frame, proto.WheelCommandFrame):
            wanted = frame.velocity_rad_s
            node.velocity_limit_rad_s = node.max_velocity_rad_s
        else:
            wanted = frame.position_rad
            vmax = frame.max_velocity_rad_s
            node.velocity_limit_rad_s = node.max_velocity_rad_s if vmax <= 0 else min(vmax, node.max_velocity_rad_s)
        target = min(max(wanted, node.lower), node.upper)
        node.clamped = target != wanted
        node.target = target
        node.last_command_s = now_s
        node.commands += 1
        if node.watchdog_hold:
            node.watchdog_hold = False
            self.changed.add(node.node_id)

    # -- time ---------------------------------------------------------------------------------
    def tick(self, now_s: float, measured_rad: np.ndarray) -> None:
        """Run the command watchdogs: a joint whose commands stopped holds where it is, a wheel stops."""
        with self._lock:
            self._measured = measured_rad.copy()
            index = {nid: i for i, nid in enumerate(self.order)}
            for nid, node in self.nodes.items():
                # Timed from the LAST command received: each command restarts the watchdog.
                if (not node.watchdog_hold and node.last_command_s is not None
                        and now_s - node.last_command_s > self.watchdog_timeout_s):
                    node.watchdog_hold = True
                    node.hold_after_s = now_s - node.last_command_s
                    node.target = 0.0 if node.wheel else float(measured_rad[index[nid]])
                    self.changed.add(nid)

    def setpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint target positions and velocity limits in joint-table order."""
        with self._lock:
            return (np.array([self.nodes[n].target for n in self.order]),
                    np.array([self.nodes[n].velocity_limit_rad_s for n in self.order]))

    def wheel_setpoints(self) -> np.ndarray:
        """Wheel target velocities (rad/s) in ``WHEELS`` order: 0 in hold and under e-stop."""
        with self._lock:
            return np.array([0.0 if self.estop or self.nodes[n].watchdog_hold else self.nodes[n].target
                             for n in self.wheel_order])

    # -- frames out ---------------------------------------------------------------------------
    def state_frames(self, positions: np.ndarray, velocities: np.ndarray, only: set[int] | None = None,
                     wheel_velocities: np.ndarray | None = None) -> list[can.Message]:
        """JointState (and, given wheel velocities, WheelState) frames for every node or only the given ones."""
        out = []
        with self._lock:
            for i, nid in enumerate(self.order):
                if (only is not None and nid not in only) or self.wheels_only:
                    continue
                node = self.nodes[nid]
                node.state_counter += 1
                out.append(proto.encode_state(nid, float(positions[i]), float(velocities[i]),
                                              watchdog_hold=node.watchdog_hold, estop_latched=self.estop,
                                              clamped=node.clamped, counter=node.state_counter))
            if wheel_velocities is not None:
                for i, nid in enumerate(self.wheel_order):
                    if only is not None and nid not in only:
                        continue
                    node = self.nodes[nid]
                    node.state_counter += 1
                    out.append(proto.encode_wheel_state(nid, float(wheel_velocities[i]),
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
            for nid, node in self.nodes.items():
                if self.wheels_only and not node.wheel:
                    continue
                node.hb_counter += 1
                state = (proto.HB_ESTOP if self.estop else
                         proto.HB_WATCHDOG_HOLD if node.watchdog_hold else proto.HB_OPERATIONAL)
                out.append(proto.encode_heartbeat(nid, state, node.hb_counter))
        return out

    def summary(self) -> dict[str, dict]:
        """Per-node view for hubot/sim/state (wheels: ``target`` is a velocity)."""
        with self._lock:
            return {n.name: {"node": n.node_id, ("target_rad_s" if n.wheel else "target_rad"): round(n.target, 4),
                             "watchdog_hold": n.watchdog_hold, "clamped": n.clamped, "commands": n.commands,
                             "hold_after_ms": None if n.hold_after_s is None else round(n.hold_after_s * 1000, 1)}
                    for n in self.nodes.values()}

    def bus_report(self) -> dict[str, object]:
        """Session and frame counters for hubot/sim/state."""
        with self._lock:
            c = self.counters
            return {"session": None if self.session is None else f"{self.session:04x}", "frames": c.frames,
                    "rejected": c.rejected, "refused": c.refused, "ignored": c.ignored,
                    "commands_during_estop": c.commands_during_estop, "sessions_adopted": c.sessions_adopted,
                    "reasons": dict(c.reasons)}
