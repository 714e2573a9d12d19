"""The sim's joint servos as CiA 402 drives: one CANopen node per joint, Cyclic Synchronous Position.

Each joint is a ``canopen.LocalNode`` built from ``common/can/cia402/joint_drive.eds`` (its SDO
server, NMT slave, PDOs and EMCY producer) with the state machine of ``common.can.cia402.states``.
On SYNC a drive takes the controlword and target of its RPDO and sends its TPDOs; ``tick`` moves
each set-point toward its target within the joint's velocity and acceleration limits, watches the
master's heartbeat (0x1016: lost -> quick stop and EMCY 0x8130) and sends the drive's heartbeat.
Pure logic with an explicit clock, like ``sim/servo_bank.py``: a host hands it frames (``handle``,
from a ``common.can.io.Receiver``) and calls ``tick``; tests drive both by hand. The wheels stay on
the Hubot protocol. docs/can.md, "CiA 402 drives".
"""
from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import can
import canopen
import numpy as np
from canopen.nmt import NMT_STATES
from canopen.sdo import SdoAbortedError

from common.can.cia402 import objects as ob
from common.can.cia402.states import Command, Event, State, Transition, decode_controlword, next_transition
from common.config.cia402 import DEFAULT_COUNTS_PER_RAD
from common.joints import JOINTS, NEUTRAL_POSE_RAD, Joint
from common.ratelimit import RateLimitedLog
from sim.cia402_joint import DriveNode, JointDrive, follow, ramp_down

log = logging.getLogger(__name__)

_NMT_CODE = {name: code for code, name in NMT_STATES.items()}
#: SDO abort "value range of parameter exceeded" / "general parameter incompatibility".
_ABORT_RANGE = 0x06090030
_ABORT_INCOMPATIBLE = 0x06040043
#: States in which the drive has no torque: the joint's holding brake keeps it where it is.
_NO_TORQUE = (State.NOT_READY_TO_SWITCH_ON, State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON,
              State.SWITCHED_ON, State.FAULT)


@dataclass
class DriveCounters:
    frames: int = 0
    #: Malformed frames (wrong length, wrong kind) and frames on a drive's own COB-IDs (another sender).
    rejected: int = 0
    ignored: int = 0
    handler_errors: int = 0
    send_errors: int = 0
    syncs: int = 0
    emcy_sent: int = 0
    reasons: dict[str, int] = field(default_factory=dict)


class Cia402DriveBank:
    """The joint drives of the sim: ``handle`` takes frames, ``tick`` runs the drives' control loop."""

    def __init__(self, bus: can.BusABC, counts_per_rad: Sequence[float] | None = None,
                 joints: Sequence[Joint] = JOINTS, eds_path: str | Path = ob.EDS_PATH, now_s: float = 0.0) -> None:
        counts = list(counts_per_rad) if counts_per_rad is not None else [DEFAULT_COUNTS_PER_RAD] * len(joints)
        if len(counts) != len(joints):
            raise ValueError(f"{len(counts)} counts_per_rad values for {len(joints)} joints")
        self.network = canopen.Network(bus)  # sends only: frames come in through handle()
        self.counters = DriveCounters()
        #: While a SYNC is handled: the TPDOs it makes, sent together after it.
        self._batch: list[tuple[str, int, bytes]] | None = None
        self._lock = threading.Lock()
        self._rlog = RateLimitedLog(log, period_s=5.0)
        self._last_tick_s: float | None = None
        self._now_s = now_s
        self.drives: list[JointDrive] = []
        for j, c in zip(joints, counts):
            node = DriveNode(j.node_id, canopen.import_od(str(eds_path), j.node_id))
            self.network.add_node(node)
            neutral = NEUTRAL_POSE_RAD.get(j.name, 0.0)
            d = JointDrive(j, node, float(c), position_rad=neutral, measured_rad=neutral)
            node.add_write_callback(lambda d=d, **kw: self._on_write(d, **kw))
            node.add_read_callback(lambda d=d, **kw: self._on_read(d, **kw))
            self.drives.append(d)
        self.by_name = {d.joint.name: d for d in self.drives}
        self.by_node = {d.joint.node_id: d for d in self.drives}
        self._routes: dict[int, tuple[str, JointDrive | None]] = {}
        with self._lock:
            for d in self.drives:
                self._boot(d, now_s)

    # -- frames in -------------------------------------------------------------------------------
    def handle(self, msg: can.Message, now_s: float) -> None:
        """Apply one received frame (``now_s``: its arrival on the drives' clock); bad ones are counted."""
        with self._lock:
            self.counters.frames += 1
            self._now_s = now_s
            problem = ob.frame_problem(msg)
            if problem is not None:
                self._reject(problem, msg.arbitration_id)
                return
            cid, data = msg.arbitration_id, bytes(msg.data)
            kind, drive = self._routes.get(cid, ("", None))
            if not kind and ob.HEARTBEAT_BASE < cid <= ob.HEARTBEAT_BASE + 0x7F:
                kind = "heartbeat"
            try:
                if kind == "nmt":
                    self._nmt(data, now_s)
                elif kind == "sync":
                    if len(data) > 1:
                        self._reject(f"SYNC with {len(data)} data bytes (0 or 1)", cid)
                        return
                    self._sync(now_s)
                elif kind == "rpdo":
                    want = drive.node.rpdo[1].length // 8
                    if len(data) != want:
                        self._reject(f"RPDO1 of {drive.joint.name} with {len(data)} bytes, its mapping has {want}", cid)
                        return
                    self.network.notify(cid, bytearray(data), now_s)
                elif kind == "sdo":
                    if len(data) != 8:
                        self._reject(f"SDO request with {len(data)} bytes (8)", cid)
                        return
                    self.network.notify(cid, bytearray(data), now_s)
                elif kind == "heartbeat":
                    self._heartbeat(cid - ob.HEARTBEAT_BASE, data, now_s)
                elif kind == "own":
                    self._reject(f"a frame on {drive.joint.name}'s own COB-ID (another sender)", cid)
                else:
                    self.counters.ignored += 1
            except Exception:  # a canopen callback failed: count it, log its traceback, keep running
                self.counters.handler_errors += 1
                log.exception("CiA 402 drive: handling frame 0x%03X failed", cid)

    def _reject(self, reason: str, cid: int) -> None:
        self.counters.rejected += 1
        self.counters.reasons[reason] = self.counters.reasons.get(reason, 0) + 1
        self._rlog.warning(reason, "CiA 402 drive: rejected frame 0x%03X: %s", cid, reason)

    def _build_routes(self) -> None:
        routes: dict[int, tuple[str, JointDrive | None]] = {ob.NMT_ID: ("nmt", None), ob.SYNC_ID: ("sync", None)}
        for d in self.drives:
            n = d.joint.node_id
            routes[ob.SDO_RX_BASE + n] = ("sdo", d)
            for cid in (ob.EMCY_BASE + n, ob.SDO_TX_BASE + n, ob.HEARTBEAT_BASE + n):
                routes[cid] = ("own", d)
            for m in d.node.tpdo.map.values():
                if m.enabled:
                    routes[m.cob_id] = ("own", d)
            rpdo = d.node.rpdo[1]
            if rpdo.enabled:
                routes[rpdo.cob_id] = ("rpdo", d)
        self._routes = routes

    # -- NMT and boot ----------------------------------------------------------------------------
    def _boot(self, d: JointDrive, now_s: float) -> None:
        """Power on: boot-up message, pre-operational, CiA 402 transitions 0 and 1."""
        d.node.nmt.send_command(0x81)  # INITIALISING: sends the boot-up frame
        d.node.nmt.send_command(0x80)  # PRE-OPERATIONAL: the heartbeat starts (0x1017)
        d.next_heartbeat_s = now_s
        d.master_seen_s, d.master_lost = None, False
        self._configure_from_od(d)
        self._take(d, next_transition(d.state, Event.POWER_ON), now_s)
        self._take(d, next_transition(d.state, Event.INITIALISED), now_s)

    def _configure_from_od(self, d: JointDrive) -> None:
        """Reload the PDO mappings and the heartbeat consumer from the object dictionary."""
        for pdo in (d.node.rpdo, d.node.tpdo):
            for m in pdo.map.values():
                if m.enabled and m.cob_id in self.network.subscribers \
                        and m.on_message in self.network.subscribers[m.cob_id]:
                    self.network.unsubscribe(m.cob_id, m.on_message)
            pdo.read()
        consumer = d.param(ob.CONSUMER_HEARTBEAT, 1)
        d.master_id, d.consumer_s = (consumer >> 16) & 0xFF, (consumer & 0xFFFF) / 1000.0
        d.mode = d.param(ob.MODES_OF_OPERATION)
        self._build_routes()

    def _nmt(self, data: bytes, now_s: float) -> None:
        if len(data) != 2:
            self._reject(f"NMT command with {len(data)} bytes (2)", ob.NMT_ID)
            return
        cs, node_id = data
        if cs not in ob.NMT_COMMANDS:
            self._reject(f"unknown NMT command specifier 0x{cs:02X}", ob.NMT_ID)
            return
        addressed = [d for d in self.drives if node_id in (0, d.joint.node_id)]
        before = {d.joint.node_id: d.node.nmt.state for d in addressed}
        self.network.notify(ob.NMT_ID, bytearray(data), now_s)
        for d in addressed:
            was, now = before[d.joint.node_id], d.node.nmt.state
            if was == "OPERATIONAL" and now != "OPERATIONAL":
                self._connection_lost(d, now_s)  # the master took the drive out of operation
            if cs == 0x81:  # reset node: the drive restarts with its EDS defaults
                d.node.data_store.clear()
                d.params.clear()
                d.error_code = d.error_register = 0
                self._boot(d, now_s)
            elif cs == 0x82:  # reset communication: the 0x1000-0x1FFF objects only
                for index in [i for i in d.node.data_store if 0x1000 <= i <= 0x1FFF]:
                    del d.node.data_store[index]
                for key in [k for k in d.params if 0x1000 <= k[0] <= 0x1FFF]:
                    del d.params[key]
                d.node.nmt.send_command(0x81)
                d.node.nmt.send_command(0x80)
                self._configure_from_od(d)
                d.master_seen_s, d.master_lost = None, False
            elif now == "OPERATIONAL" and was != "OPERATIONAL":
                self._configure_from_od(d)  # the master may have remapped the PDOs by SDO

    def _heartbeat(self, node_id: int, data: bytes, now_s: float) -> None:
        consumers = [d for d in self.drives if d.master_id == node_id and d.consumer_s > 0]
        if not consumers:
            self.counters.ignored += 1
            return
        if len(data) != 1 or (data[0] & 0x7F) not in ob.HEARTBEAT_STATES:
            self._reject(f"heartbeat of node {node_id} with {len(data)} bytes or an unknown state", ob.HEARTBEAT_BASE + node_id)
            return
        for d in consumers:
            d.master_seen_s = now_s

    # -- SYNC ------------------------------------------------------------------------------------
    def _sync(self, now_s: float) -> None:
        self.counters.syncs += 1
        self._batch = []  # this SYNC's TPDOs, sent in one write where the bus batches
        try:
            self._sync_drives(now_s)
        finally:
            batch, self._batch = self._batch, None
            self._flush(batch)

    def _flush(self, batch: list[tuple[str, int, bytes]]) -> None:
        many = getattr(self.network.bus, "send_many", None)
        if many is not None and batch:
            msgs = [can.Message(arbitration_id=cid, data=data, is_extended_id=False) for _, cid, data in batch]
            self._send(f"{len(msgs)} TPDOs", lambda: many(msgs))
            return
        for what, cid, data in batch:
            self._send(what, lambda cid=cid, data=data: self.network.send_message(cid, data))

    def _sync_drives(self, now_s: float) -> None:
        for d in self.drives:
            if d.node.nmt.state != "OPERATIONAL":
                continue
            d.sync_count += 1
            rpdo = d.node.rpdo[1]
            if rpdo.enabled and rpdo.timestamp is not None:
                values = {var.index: var.raw for var in rpdo}
                if ob.CONTROLWORD in values:
                    self._controlword(d, values[ob.CONTROLWORD], now_s)
                if ob.TARGET_POSITION in values and d.state is State.OPERATION_ENABLED and d.mode == ob.MODE_CSP:
                    lower, upper = d.limits_rad
                    want = values[ob.TARGET_POSITION] / d.counts_per_rad
                    d.target_rad = min(max(want, lower), upper)
                    d.internal_limit = d.target_rad != want
            for k, m in d.node.tpdo.map.items():
                if m.enabled and 1 <= m.trans_type <= 240 and d.sync_count % m.trans_type == 0:
                    self._transmit(d, k)

    def _controlword(self, d: JointDrive, cw: int, now_s: float) -> None:
        command = decode_controlword(cw, d.last_controlword)
        d.last_controlword = cw
        t = next_transition(d.state, command)
        if t is not None and t.number == 4 and d.mode != ob.MODE_CSP:
            return  # no operation without a supported mode: the drive stays Switched On
        if t is not None and t.number == 16 and d.velocity_rad_s != 0.0:
            return  # re-enabled only at rest: the quick stop ramp ends first (the command is level, it comes again)
        self._take(d, t, now_s)

    def _take(self, d: JointDrive, t: Transition | None, now_s: float) -> None:
        """Take transition ``t`` (None: stay) with its entry actions."""
        if t is None:
            return
        d.state = t.target
        d.transitions.append(t.number)
        if t.number == 4:  # enabled from rest: the set-point starts where the joint is
            d.position_rad, d.velocity_rad_s, d.target_rad = d.measured_rad, 0.0, None
        elif t.number == 16:  # re-enabled after a quick stop: from where the ramp left it, at rest
            d.velocity_rad_s, d.target_rad = 0.0, None
        elif t.number == 15:
            d.error_code, d.following_error, d.following_since_s = 0, False, None
        if t.number in (4, 15, 16) and d.error_register:
            d.error_register = 0
            self._emcy(d, 0)  # error reset
        if t.target in (State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE):
            d.target_rad = None
        log.info("drive %s (node %d): transition %d -> %s", d.joint.name, d.joint.node_id, t.number, t.target.value)

    def _fault(self, d: JointDrive, code: int, register: int, now_s: float) -> None:
        t = next_transition(d.state, Event.FAULT)
        if t is None:
            return  # already faulted
        d.error_code = code
        d.error_register |= register | ob.ERR_GENERIC
        self._take(d, t, now_s)
        self._emcy(d, code)

    def _connection_lost(self, d: JointDrive, now_s: float) -> None:
        """The abort connection option (0x6007): what an enabled drive does when its master is gone."""
        if d.state is not State.OPERATION_ENABLED:
            return
        option = d.param(ob.ABORT_CONNECTION_OPTION)
        if option == 1:
            self._fault(d, ob.EMCY_HEARTBEAT_LOST, ob.ERR_COMMUNICATION, now_s)
        elif option == 2:
            self._take(d, next_transition(d.state, Command.DISABLE_VOLTAGE), now_s)
        elif option == 3:
            self._take(d, next_transition(d.state, Command.QUICK_STOP), now_s)

    # -- frames out ------------------------------------------------------------------------------
    def _send(self, what: str, fn) -> None:
        try:
            fn()
        except (can.CanError, OSError, RuntimeError) as err:
            self.counters.send_errors += 1
            self._rlog.warning("send", "CiA 402 drive: sending %s failed (%d so far): %s", what,
                               self.counters.send_errors, err)

    def _transmit(self, d: JointDrive, pdo_no: int) -> None:
        m = d.node.tpdo[pdo_no]
        for var in m:
            var.raw = self._live(d, var.index)
        if self._batch is not None:
            self._batch.append((f"TPDO{pdo_no} of {d.joint.name}", m.cob_id, bytes(m.data)))
        else:
            self._send(f"TPDO{pdo_no} of {d.joint.name}", m.transmit)
        if any(var.index == ob.STATUSWORD for var in m):
            d.sent_statusword = d.statusword

    def _emcy(self, d: JointDrive, code: int) -> None:
        self.counters.emcy_sent += 1
        if code:
            self._send(f"EMCY of {d.joint.name}", lambda: d.node.emcy.send(code, d.error_register))
        else:
            self._send(f"EMCY reset of {d.joint.name}", lambda: d.node.emcy.reset(d.error_register))

    def _live(self, d: JointDrive, index: int) -> int:
        """The live value of an object the drive maps into TPDOs or answers by SDO."""
        if index == ob.STATUSWORD:
            return d.statusword
        if index == ob.POSITION_ACTUAL:
            return ob.to_counts(d.measured_rad, d.counts_per_rad)
        if index == ob.VELOCITY_ACTUAL:
            return ob.to_counts(d.measured_velocity_rad_s, d.counts_per_rad)
        if index == ob.MODES_OF_OPERATION_DISPLAY:
            return d.mode
        if index == ob.ERROR_CODE:
            return d.error_code
        if index == ob.ERROR_REGISTER:
            return d.error_register
        return d.param(index)

    # -- object dictionary access by SDO ------------------------------------------------------------
    def _on_read(self, d: JointDrive, index: int, subindex: int, od) -> int | None:
        if index in (ob.STATUSWORD, ob.POSITION_ACTUAL, ob.VELOCITY_ACTUAL, ob.MODES_OF_OPERATION_DISPLAY,
                     ob.ERROR_CODE, ob.ERROR_REGISTER):
            return self._live(d, index)
        return None

    def _on_write(self, d: JointDrive, index: int, subindex: int, od, data: bytes) -> None:
        """Check and apply an SDO write (called before canopen stores it; raising aborts the transfer)."""
        value = od.decode_raw(data)
        if index == ob.MODES_OF_OPERATION:
            if value not in (0, ob.MODE_CSP):
                raise SdoAbortedError(_ABORT_RANGE)  # only Cyclic Synchronous Position (8) is supported
            d.mode = value
        elif index == ob.CONSUMER_HEARTBEAT and subindex == 1:
            d.master_id, d.consumer_s = (value >> 16) & 0xFF, (value & 0xFFFF) / 1000.0
            d.master_seen_s, d.master_lost = None, False  # monitoring starts with the next heartbeat
        elif index == ob.ABORT_CONNECTION_OPTION and value not in (0, 1, 2, 3):
            raise SdoAbortedError(_ABORT_RANGE)
        elif index == ob.QUICK_STOP_OPTION and value not in (1, 2, 5, 6):
            raise SdoAbortedError(_ABORT_RANGE)
        elif index == ob.CONTROLWORD:
            self._controlword(d, value, self._now_s)
        elif index in (0x1400, 0x1600, 0x1800, 0x1801, 0x1A00, 0x1A01) and d.node.nmt.state == "OPERATIONAL":
            raise SdoAbortedError(_ABORT_INCOMPATIBLE)  # PDOs are remapped in pre-operational only
        d.params[index, subindex] = value

    # -- the drives' control loop ----------------------------------------------------------------------
    def tick(self, now_s: float, measured_positions: Sequence[float] | np.ndarray) -> None:
        """One step of every drive at ``now_s`` with the joints' measured positions (JOINTS order)."""
        measured = np.asarray(measured_positions, dtype=float)
        if measured.shape != (len(self.drives),):
            raise ValueError(f"measured positions of shape {measured.shape}, expected ({len(self.drives)},)")
        with self._lock:
            dt = 0.0 if self._last_tick_s is None else max(0.0, now_s - self._last_tick_s)
            self._last_tick_s = now_s
            self._now_s = now_s
            for d, x in zip(self.drives, measured):
                self._tick_drive(d, now_s, float(x), dt)

    def _tick_drive(self, d: JointDrive, now_s: float, x: float, dt: float) -> None:
        if math.isfinite(x):
            if dt > 0:
                d.measured_velocity_rad_s = (x - d.measured_rad) / dt
            d.measured_rad = x
        if d.node.heartbeat_period_s > 0 and d.next_heartbeat_s is not None and now_s >= d.next_heartbeat_s:
            code = _NMT_CODE.get(d.node.nmt.state, 0)
            self._send(f"heartbeat of {d.joint.name}",
                       lambda: self.network.send_message(ob.HEARTBEAT_BASE + d.joint.node_id, bytes([code])))
            d.next_heartbeat_s += d.node.heartbeat_period_s
            if d.next_heartbeat_s < now_s:  # fell behind (a stall): no burst, the next one a period from now
                d.next_heartbeat_s = now_s + d.node.heartbeat_period_s
        if (d.consumer_s > 0 and d.master_seen_s is not None and not d.master_lost
                and now_s - d.master_seen_s > d.consumer_s):
            d.master_lost = True
            d.lost_after_s = now_s - d.master_seen_s
            d.error_register |= ob.ERR_COMMUNICATION | ob.ERR_GENERIC
            log.warning("drive %s: no heartbeat from the master (node %d) for %.0f ms", d.joint.name, d.master_id,
                        d.lost_after_s * 1000)
            self._emcy(d, ob.EMCY_HEARTBEAT_LOST)
            self._connection_lost(d, now_s)
        if d.master_lost and d.master_seen_s is not None and now_s - d.master_seen_s <= d.consumer_s:
            d.master_lost = False  # heard again; the error clears with the next enable (EMCY reset)
        if d.pending_fault is not None:
            code, d.pending_fault = d.pending_fault, None
            self._fault(d, code, ob.ERR_GENERIC, now_s)
        self._check_following(d, now_s)
        self._move(d, now_s, dt)
        if d.node.nmt.state == "OPERATIONAL" and d.statusword != d.sent_statusword:
            self._transmit(d, 1)  # event-driven TPDO1: the statusword changed

    def _check_following(self, d: JointDrive, now_s: float) -> None:
        window = d.param(ob.FOLLOWING_ERROR_WINDOW)
        if d.state is not State.OPERATION_ENABLED or window == ob.FOLLOWING_ERROR_OFF:
            d.following_since_s = None
            return
        if abs(d.position_rad - d.measured_rad) * d.counts_per_rad <= window:
            d.following_since_s = None
            d.following_error = False
            return
        if d.following_since_s is None:
            d.following_since_s = now_s
        elif now_s - d.following_since_s > d.param(ob.FOLLOWING_ERROR_TIMEOUT) / 1000.0:
            d.following_error = True
            self._fault(d, ob.EMCY_FOLLOWING_ERROR, ob.ERR_DEVICE_PROFILE, now_s)

    def _move(self, d: JointDrive, now_s: float, dt: float) -> None:
        lower, upper = d.limits_rad
        if d.state in _NO_TORQUE:
            d.position_rad, d.velocity_rad_s = d.measured_rad, 0.0  # the brake holds the joint where it is
            return
        if d.state is State.OPERATION_ENABLED:
            if d.target_rad is not None and dt > 0:
                d.position_rad, d.velocity_rad_s = follow(d.position_rad, d.velocity_rad_s, d.target_rad,
                                                          d.max_velocity_rad_s, d.max_acceleration_rad_s2, dt)
        elif dt > 0:  # Quick Stop Active, Fault Reaction Active: ramp down, then hold
            d.position_rad, d.velocity_rad_s = ramp_down(d.position_rad, d.velocity_rad_s,
                                                         d.quick_stop_deceleration_rad_s2, dt)
            if d.velocity_rad_s == 0.0:
                if d.state is State.FAULT_REACTION_ACTIVE:
                    self._take(d, next_transition(d.state, Event.REACTION_DONE), now_s)
                elif d.param(ob.QUICK_STOP_OPTION) in (1, 2):
                    self._take(d, next_transition(d.state, Event.STOPPED), now_s)
        if not lower <= d.position_rad <= upper:
            d.position_rad, d.velocity_rad_s = min(max(d.position_rad, lower), upper), 0.0

    # -- views for the sim loop and tests ----------------------------------------------------------
    def setpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """Target positions (rad) and velocity limits (rad/s) for the joints' servo loops, JOINTS order."""
        with self._lock:
            return (np.array([d.position_rad for d in self.drives]),
                    np.array([d.max_velocity_rad_s for d in self.drives]))

    def states(self) -> dict[str, State]:
        """Each joint's CiA 402 state."""
        with self._lock:
            return {d.joint.name: d.state for d in self.drives}

    def state(self, name: str) -> State:
        with self._lock:
            return self.by_name[name].state

    def inject_fault(self, name: str, code: int = ob.EMCY_DEVICE_HARDWARE) -> None:
        """Make a drive fault at its next tick (a failure scenario): Fault Reaction Active, then Fault."""
        if not 0 < code <= 0xFFFF:
            raise ValueError(f"EMCY error code 0x{code:X} is not a 16-bit non-zero code")
        with self._lock:
            self.by_name[name].pending_fault = code

    def summary(self) -> dict[str, dict]:
        """Per joint: node, CiA 402 state, NMT state, set-point and the last master loss (for hubot/sim/state)."""
        with self._lock:
            return {d.joint.name: {"node": d.joint.node_id, "state": d.state.value, "nmt": d.node.nmt.state,
                                   "setpoint_rad": round(d.position_rad, 4), "error_code": f"0x{d.error_code:04X}",
                                   "master_lost": d.master_lost,
                                   "lost_after_ms": None if d.lost_after_s is None else round(d.lost_after_s * 1000, 1)}
                    for d in self.drives}

    def bus_report(self) -> dict[str, object]:
        with self._lock:
            c = self.counters
            return {"frames": c.frames, "rejected": c.rejected, "ignored": c.ignored, "syncs": c.syncs,
                    "handler_errors": c.handler_errors, "send_errors": c.send_errors, "emcy_sent": c.emcy_sent,
                    "reasons": dict(c.reasons)}

    def close(self) -> None:
        """Detach the nodes from the network (no thread or timer runs here; the bus is the caller's)."""
        with self._lock:
            for node_id in list(self.network):
                del self.network[node_id]
