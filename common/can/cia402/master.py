"""The CiA 402 master of the motion process: NMT, SDO set-up, SYNC, PDOs, heartbeat and EMCY with ``canopen``.

Start-up: every drive to pre-operational (NMT), configured by SDO (heartbeat consumer and
producer, abort connection = quick stop, limits in counts, op mode 8, the PDO mappings),
operational, then stepped through the CiA 402 state machine to Operation Enabled by PDO. One
command loop at ``sync_rate_hz`` sends each drive's RPDO1 (controlword + target position), then
SYNC, and the master's heartbeat; a loop that stalls or breaks stops beating, and the drives
quick-stop by themselves within their consumer time. ``canopen``'s ``BaseNode402`` is not used:
its state setter blocks one drive at a time and polls; here every drive takes one step per SYNC,
with the same table (``states``) as the sim's drives.
"""
from __future__ import annotations

import copy
import logging
import math
import struct
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

import can
import canopen
from canopen.emcy import EmcyError
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from common.can import plausibility
from common.can.cia402 import Cia402Error
from common.can.cia402 import objects as ob
from common.can.cia402.states import (CW_FAULT_RESET, Command, State, command_toward, controlword,
                                      decode_statusword)
from common.can.io import Every, FixedRateLoop, Receiver
from common.config.cia402 import Cia402Config
from common.joints import JOINTS, Joint
from common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)
# canopen logs every PDO mapping step at INFO and an unanswered SDO at ERROR; this module says both once, plainly.
logging.getLogger("canopen").setLevel(logging.WARNING)
logging.getLogger("canopen.sdo.client").setLevel(logging.CRITICAL)

#: Fault reset edges a release (or start) allows per drive; a drive still in Fault after them stays there.
FAULT_RESET_ATTEMPTS = 3
#: SDO configuration runs on this many drives at a time (each drive has its own SDO channel).
CONFIG_WORKERS = 4
#: The background bring-up looks for drives to set up this often (s); retries a heard drive that failed
#: after BRING_UP_RETRY_S, and probes a drive never heard every BRING_UP_PROBE_S.
BRING_UP_POLL_S = 0.2
BRING_UP_RETRY_S = 1.0
BRING_UP_PROBE_S = 5.0
#: The PDO layouts this master maps (``ob.RPDO1_MAP``, ``ob.TPDO1_MAP``, ``ob.TPDO2_MAP``), little-endian.
RPDO1_STRUCT = struct.Struct("<Hi")
TPDO1_STRUCT = struct.Struct("<Hi")
TPDO2_STRUCT = struct.Struct("<i")
#: Heartbeat NMT states that mean the drive rebooted and lost its set-up: boot-up, pre-operational.
REBOOTED_NMT_STATES = (0x00, 0x7F)
#: A pre-operational heartbeat this soon after the start was sent before the drive heard it (s).
START_SETTLE_S = 1.0


@dataclass(frozen=True)
class EmcyEvent:
    """One EMCY frame from a drive: CiA 301 error code and error register (0x1001)."""

    node_id: int
    joint: str
    code: int
    register: int
    data: bytes
    now_s: float

    @property
    def description(self) -> str:
        return EmcyError(self.code, self.register, self.data, self.now_s).get_desc()


@dataclass
class _Drive:
    joint: Joint
    node: canopen.RemoteNode
    counts_per_rad: float
    statusword: int | None = None
    state: State | None = None
    position_rad: float | None = None
    velocity_rad_s: float | None = None
    last_tpdo_s: float | None = None
    last_heartbeat_s: float | None = None
    goal: State = State.OPERATION_ENABLED
    #: The requested target (rad, clamped); None: hold where the drive was enabled.
    want_rad: float | None = None
    #: The target last sent (rad): the measured position while not enabled, so an enable never jumps;
    #: the driver's limiter (re)starts here (``JointHealth.hold_rad``), so its stream and this agree.
    sent_rad: float | None = None
    last_controlword: int = 0
    resets_left: int = 0
    last_emcy: EmcyEvent | None = None
    lost: bool = False
    #: Set up by SDO and started (NMT operational); cleared when its heartbeat says it rebooted.
    configured: bool = False
    #: When the bring-up may next try to set it up (monotonic s).
    next_try_s: float = 0.0
    #: When it was last started (NMT operational, monotonic s).
    started_s: float | None = None
    #: Implausible TPDO1s in a row, and the last of them (rad, s): a consistent run of them is the drive's word.
    implausible_run: int = 0
    candidate: tuple[float, float] | None = None


class Cia402Master:
    """The joints' CiA 402 drives on one python-can bus (the bus stays the caller's to shut down)."""

    def __init__(self, bus: can.BusABC, cfg: Cia402Config, *, on_emcy: Callable[[EmcyEvent], None] | None = None,
                 on_foreign: Callable[[int, str], None] | None = None,
                 on_forged: Callable[[str, str], None] | None = None,
                 joints: Sequence[Joint] = JOINTS, eds_path: str | Path = ob.EDS_PATH,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.bus, self.cfg, self.on_emcy, self.on_foreign, self.clock = bus, cfg, on_emcy, on_foreign, clock
        self.on_forged = on_forged
        self.period_s = 1.0 / cfg.sync_rate_hz
        self.network = canopen.Network(bus)  # no notifier of its own: frames come in through handle()
        self.drives: list[_Drive] = []
        for j in joints:
            node = canopen.RemoteNode(j.node_id, canopen.import_od(str(eds_path), j.node_id))
            node.sdo.RESPONSE_TIMEOUT = cfg.sdo_timeout_s
            self.network.add_node(node)
            d = _Drive(j, node, cfg.counts_per_rad_of(j.name))
            node.emcy.add_callback(lambda e, d=d: self._on_emcy(d, e))
            node.nmt.add_heartbeat_callback(lambda state, d=d: self._on_heartbeat(d, state))
            self.drives.append(d)
        self.by_name = {d.joint.name: d for d in self.drives}
        self._routes = self._build_routes()
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._bring_up_thread: threading.Thread | None = None
        self._heartbeat = Every(1000.0 / cfg.master_heartbeat_ms, clock())
        self._rx: Receiver | None = None
        self._closed = False
        self._rlog = RateLimitedLog(log, period_s=5.0)
        self.frames = self.rejected = self.foreign = self.ignored = self.implausible = 0
        self.rejected_targets = self.send_errors = self.cycles = 0
        self.reasons: dict[str, int] = {}
        #: Quick-stopped by the caller: a drive brought up meanwhile starts in Quick Stop too.
        self._stopped = False
        #: Every frame of a cycle passes this gate; a quick stop takes it once and bumps the epoch.
        self._gate = threading.Lock()
        self._epoch = 0

    # -- life cycle ------------------------------------------------------------------------------
    def start(self) -> Cia402Master:
        """NMT pre-operational, SDO set-up, operational, command loop; returns once every drive is Operation Enabled.

        Raises Cia402Error naming the drives that could not be set up or enabled (and closes).
        """
        try:
            self._rx = Receiver(self.bus, self.handle, "cia402-master-rx")
            self.network.nmt.state = "PRE-OPERATIONAL"  # broadcast: an enabled drive quick-stops (abort connection)
            with ThreadPoolExecutor(max_workers=CONFIG_WORKERS, thread_name_prefix="cia402-sdo") as pool:
                for _ in pool.map(self._configure, self.drives):
                    pass
            with self._cond:
                for d in self.drives:
                    d.goal, d.resets_left, d.configured = State.OPERATION_ENABLED, FAULT_RESET_ATTEMPTS, True
            for d in self.drives:
                d.started_s = time.monotonic()
                d.node.nmt.state = "OPERATIONAL"
            self._thread = threading.Thread(target=self._run, name="cia402-cycle", daemon=True)
            self._thread.start()
            self.wait_states(State.OPERATION_ENABLED, self.cfg.startup_timeout_s)
            with self._cond:
                for d in self.drives:
                    d.resets_left = 0  # from now on a fault waits for release()
        except BaseException:
            self.close(quick_stop=True)
            raise
        log.info("CiA 402: %d drives in Operation Enabled (SYNC %.0f Hz)", len(self.drives), self.cfg.sync_rate_hz)
        return self

    def start_in_background(self) -> Cia402Master:
        """Bring the drives up as they appear, for a caller that owns the command loop and the receiver.

        Returns at once. The caller hands every frame for the drives to :meth:`handle` and calls
        :meth:`cycle` once per command period; a bring-up thread sets up by SDO each drive it hears
        (and every few seconds one it does not), starts it and lets the cycle enable it. A drive
        whose heartbeat says it rebooted (boot-up or pre-operational) is set up again, so a drive,
        or the whole sim, may start before or after the motion process.
        """
        with self._cond:
            for d in self.drives:
                d.goal = State.OPERATION_ENABLED
        self._bring_up_thread = threading.Thread(target=self._bring_up_loop, name="cia402-bring-up", daemon=True)
        self._bring_up_thread.start()
        return self

    def _bring_up_loop(self) -> None:
        with ThreadPoolExecutor(max_workers=CONFIG_WORKERS, thread_name_prefix="cia402-sdo") as pool:
            while not self._stop.wait(BRING_UP_POLL_S):
                now = time.monotonic()
                with self._cond:
                    due = [d for d in self.drives if not d.configured and now >= d.next_try_s]
                    for d in due:  # a silent drive is probed now and then; one heard is set up at once
                        d.next_try_s = now + (BRING_UP_RETRY_S if d.last_heartbeat_s is not None
                                              else BRING_UP_PROBE_S)
                if not due:
                    continue
                for d, err in zip(due, pool.map(self._try_bring_up, due)):
                    if err is not None:
                        self._rlog.warning(f"bring-up {d.joint.name}", "CiA 402: %s; trying again", err)

    def _try_bring_up(self, d: _Drive) -> Cia402Error | None:
        try:
            self._configure(d)
        except Cia402Error as err:
            return err
        if self._stop.is_set():
            return None
        with self._cond:
            d.configured, d.resets_left, d.started_s = True, FAULT_RESET_ATTEMPTS, time.monotonic()
            d.goal = State.QUICK_STOP_ACTIVE if self._stopped else State.OPERATION_ENABLED
        d.node.nmt.state = "OPERATIONAL"
        return None

    def close(self, quick_stop: bool = True) -> None:
        """Stop the command loop (joined with a deadline) and the receiver; idempotent.

        With ``quick_stop`` the drives get a last quick stop, so they hold where they are; without
        it the master just falls silent, like a crashed one, and the drives stop on their own
        heartbeat consumer.
        """
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
            if self._thread.is_alive():
                log.error("CiA 402 command loop did not stop within 2 s")
        if self._bring_up_thread is not None:
            self._bring_up_thread.join(2.0 * self.cfg.sdo_timeout_s + 1.0)
        if quick_stop and (self._thread is not None or self._bring_up_thread is not None):
            self._quick_stop_now()
        if self._rx is not None:
            self._rx.stop()
        for node_id in list(self.network):
            del self.network[node_id]

    def __enter__(self) -> Cia402Master:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- configuration by SDO --------------------------------------------------------------------------
    def _configure(self, d: _Drive) -> None:
        name, n, c = d.joint.name, d.joint.node_id, d.counts_per_rad
        try:
            device = d.node.sdo[ob.DEVICE_TYPE].raw
            if device & 0xFFFF != ob.PROFILE_402:
                raise Cia402Error(f"drive {name} (node {n}) is not a CiA 402 drive (device type 0x{device:08X})")
            if not d.node.sdo[ob.SUPPORTED_DRIVE_MODES].raw & ob.CSP_SUPPORTED_BIT:
                raise Cia402Error(f"drive {name} (node {n}) does not support Cyclic Synchronous Position (0x6502)")
            cfg, j = self.cfg, d.joint
            writes = [
                (ob.CONSUMER_HEARTBEAT, 1, (cfg.master_node_id << 16) | cfg.consumer_heartbeat_ms),
                (ob.PRODUCER_HEARTBEAT, 0, cfg.drive_heartbeat_ms),
                (ob.ABORT_CONNECTION_OPTION, 0, ob.ABORT_QUICK_STOP),
                (ob.QUICK_STOP_OPTION, 0, ob.QUICK_STOP_AND_HOLD),
                (ob.MAX_PROFILE_VELOCITY, 0, round(j.max_velocity_rad_s * c)),
                (ob.MAX_ACCELERATION, 0, round(j.max_acceleration_rad_s2 * c)),
                (ob.QUICK_STOP_DECELERATION, 0, round(j.max_acceleration_rad_s2 * c)),
                (ob.SOFTWARE_POSITION_LIMIT, 1, ob.to_counts(j.lower_rad, c)),
                (ob.SOFTWARE_POSITION_LIMIT, 2, ob.to_counts(j.upper_rad, c)),
                (ob.FOLLOWING_ERROR_WINDOW, 0,
                 round(cfg.following_error_rad * c) if cfg.following_error_rad > 0 else ob.FOLLOWING_ERROR_OFF),
                (ob.MODES_OF_OPERATION, 0, ob.MODE_CSP),
            ]
            for index, sub, value in writes:
                var = d.node.sdo[index] if sub == 0 else d.node.sdo[index][sub]
                var.raw = value
            self._map(d.node.rpdo[1], ob.RPDO1_MAP, ob.RPDO1_BASE + n, ob.SYNC_EVERY)
            self._map(d.node.tpdo[1], ob.TPDO1_MAP, ob.TPDO1_BASE + n, cfg.position_every_n_sync)
            self._map(d.node.tpdo[2], ob.TPDO2_MAP, ob.TPDO2_BASE + n, cfg.velocity_every_n_sync)
        except SdoCommunicationError as err:
            raise Cia402Error(f"drive {name} (node {n}) does not answer SDO ({err}): is it powered and on "
                              f"this bus?") from err
        except SdoAbortedError as err:
            raise Cia402Error(f"drive {name} (node {n}) refused its set-up: {err}") from err
        log.info("CiA 402 drive %s (node %d) configured", name, n)

    @staticmethod
    def _map(pdo: canopen.pdo.PdoMap, layout: tuple[tuple[int, int], ...], cob_id: int, trans_type: int) -> None:
        pdo.clear()
        for index, bits in layout:
            pdo.add_variable(index, 0, bits)
        pdo.cob_id, pdo.trans_type, pdo.enabled = cob_id, trans_type, True
        pdo.save()  # by SDO: disable, transmission type, mapping, enable; then subscribes for reception

    # -- frames in ------------------------------------------------------------------------------------
    def _build_routes(self) -> dict[int, tuple[str, int, _Drive | None]]:
        routes: dict[int, tuple[str, int, _Drive | None]] = {
            ob.NMT_ID: ("own", 0, None), ob.SYNC_ID: ("own", 0, None),
            ob.HEARTBEAT_BASE + self.cfg.master_node_id: ("own", 0, None)}
        for d in self.drives:
            n = d.joint.node_id
            routes.update({ob.TPDO1_BASE + n: ("TPDO1", ob.pdo_bytes(ob.TPDO1_MAP), d),
                           ob.TPDO2_BASE + n: ("TPDO2", ob.pdo_bytes(ob.TPDO2_MAP), d),
                           ob.EMCY_BASE + n: ("EMCY", 8, d), ob.HEARTBEAT_BASE + n: ("heartbeat", 1, d),
                           ob.SDO_TX_BASE + n: ("SDO response", 8, d),
                           ob.RPDO1_BASE + n: ("own", 0, d), ob.SDO_RX_BASE + n: ("own", 0, d)})
        return routes

    def handle(self, msg: can.Message, now_s: float) -> None:
        """Check one received frame and take it (the Receiver's handler; ``now_s``: arrival).

        The TPDOs, mapped by this master itself (``ob.TPDO1_MAP``, ``ob.TPDO2_MAP``), are decoded here with
        one ``struct`` call; EMCY, heartbeats and SDO answers go to ``canopen``.
        """
        self.frames += 1
        problem = ob.frame_problem(msg)
        cid = msg.arbitration_id
        kind, length, drive = self._routes.get(cid, ("", 0, None))
        if problem is None and not kind:
            self.ignored += 1
            return
        if problem is None and kind == "own":
            self.foreign += 1
            self._reject("a frame on one of the master's own COB-IDs (another sender)", cid)
            if self.on_foreign is not None:
                self.on_foreign(cid, self._own_kind(cid))
            return
        elif problem is None and len(msg.data) != length:
            problem = f"{kind} with {len(msg.data)} bytes ({length})"
        elif problem is None and kind == "heartbeat" and (msg.data[0] & 0x7F) not in ob.HEARTBEAT_STATES:
            problem = f"heartbeat with unknown NMT state 0x{msg.data[0]:02X}"
        if problem is not None:
            self._reject(problem, cid)
            return
        if kind == "TPDO1":
            self._on_tpdo1(drive, *TPDO1_STRUCT.unpack(msg.data), now_s)
        elif kind == "TPDO2":
            self._on_tpdo2(drive, *TPDO2_STRUCT.unpack(msg.data))
        else:
            self.network.notify(cid, bytearray(msg.data), now_s)

    def owns(self, arbitration_id: int) -> bool:
        """True for a COB-ID this master sends or listens to (the NMT, SYNC and every drive's)."""
        return arbitration_id in self._routes

    def _own_kind(self, cid: int) -> str:
        if cid == ob.NMT_ID:
            return "NMT"
        if cid == ob.SYNC_ID:
            return "SYNC"
        if cid == ob.HEARTBEAT_BASE + self.cfg.master_node_id:
            return "master heartbeat"
        return "RPDO1" if ob.RPDO1_BASE < cid <= ob.RPDO1_BASE + 0x7F else "SDO request"

    def _reject(self, reason: str, cid: int) -> None:
        self.rejected += 1
        self.reasons[reason] = self.reasons.get(reason, 0) + 1
        self._rlog.warning(reason, "CiA 402 master: rejected frame 0x%03X: %s", cid, reason)

    def _on_tpdo1(self, d: _Drive, sw: int, counts: int, now_s: float) -> None:
        try:
            state = decode_statusword(sw)
        except ValueError as err:
            self._reject(f"TPDO1: {err}", ob.TPDO1_BASE + d.joint.node_id)
            return
        why = self._implausible(d, counts / d.counts_per_rad, now_s)
        if why is not None:
            self.implausible += 1
            self._reject(f"TPDO1: {why}", ob.TPDO1_BASE + d.joint.node_id)
            if self.on_forged is not None:
                self.on_forged(d.joint.name, why)
            return
        with self._cond:
            x = counts / d.counts_per_rad
            if state is not d.state:
                log.info("drive %s (node %d): %s", d.joint.name, d.joint.node_id, state.value)
                self._cond.notify_all()  # wait_states() waits on state changes only
                if state is State.OPERATION_ENABLED:
                    d.sent_rad, d.want_rad = x, None  # enabled here: hold where this frame says it is
            d.statusword, d.state, d.position_rad, d.last_tpdo_s = sw, state, x, now_s

    def _implausible(self, d: _Drive, x: float, now_s: float) -> str | None:
        """Why a position actual cannot be this drive's (None: it can): outside its range, or faster than the joint.

        The same rule as the Hubot protocol's JointStates (``common/can/plausibility.py``).
        """
        j = d.joint
        if not plausibility.in_range(j, x):
            return f"position {x:.3f} rad outside {j.name}'s range"
        with self._cond:
            if d.position_rad is None or d.last_tpdo_s is None:
                return None

            def follows(x0: float, t0: float) -> bool:
                return abs(x - x0) <= plausibility.step_limit_rad(j.max_velocity_rad_s, now_s - t0)
            if follows(d.position_rad, d.last_tpdo_s):
                d.implausible_run, d.candidate = 0, None
                return None
            d.implausible_run = d.implausible_run + 1 if d.candidate and follows(*d.candidate) else 1
            d.candidate = (x, now_s)
            if d.implausible_run >= plausibility.RESYNC_FRAMES:
                d.implausible_run, d.candidate = 0, None
                return None
            return f"{j.name} jumped {x - d.position_rad:+.3f} rad in {1000 * (now_s - d.last_tpdo_s):.0f} ms"

    def _on_tpdo2(self, d: _Drive, counts: int) -> None:
        with self._cond:
            d.velocity_rad_s = counts / d.counts_per_rad

    def _on_heartbeat(self, d: _Drive, nmt_state: int) -> None:
        with self._cond:
            if not d.configured and (d.last_heartbeat_s is None or nmt_state == 0x00):
                d.next_try_s = 0.0  # heard (or booted) while waiting for a probe: set it up now, not at the next
            d.last_heartbeat_s = d.node.nmt.timestamp
            settled = d.started_s is None or time.monotonic() - d.started_s > START_SETTLE_S
            if d.configured and (nmt_state == 0x00 or (nmt_state in REBOOTED_NMT_STATES and settled)):
                # It rebooted (power, reset node, a restarted sim): its set-up is gone, the bring-up redoes it.
                d.configured, d.state, d.statusword, d.next_try_s = False, None, None, 0.0
                d.position_rad = d.last_tpdo_s = None  # it may come back anywhere: its next position is its word
                log.warning("drive %s (node %d) rebooted (heartbeat: %s): setting it up again", d.joint.name,
                            d.joint.node_id, ob.HEARTBEAT_STATES.get(nmt_state, nmt_state))

    def _on_emcy(self, d: _Drive, e: EmcyError) -> None:
        event = EmcyEvent(d.joint.node_id, d.joint.name, e.code, e.register, bytes(e.data), e.timestamp)
        with self._cond:
            d.last_emcy = event
            self._cond.notify_all()
        (log.info if e.code == 0 else log.warning)("EMCY from %s (node %d): 0x%04X %s, register 0x%02X",
                                                   d.joint.name, d.joint.node_id, e.code, event.description, e.register)
        if self.on_emcy is not None:
            try:
                self.on_emcy(event)
            except Exception:  # the listener's bug must not end reception; its traceback is logged
                log.exception("CiA 402 master: EMCY callback failed")

    # -- the command loop -----------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            for now in FixedRateLoop(self.cfg.sync_rate_hz, self._stop, clock=self.clock):
                self.cycle(now)
        except Exception:  # a broken loop must stop beating: the drives then quick-stop on their consumer time
            log.exception("CiA 402 command loop failed; its heartbeat stops, the drives will quick-stop")

    def cycle(self, now_s: float) -> None:
        """One command period: each started drive's RPDO1, then SYNC, and the master's heartbeat when due.

        The frames are built under the lock and sent after it, each through the gate: a quick stop
        never waits for a cycle's sends (at most for one frame), and once it has passed the gate no
        frame built before it goes out.
        """
        with self._cond:
            epoch = self._epoch
            frames = [self._command(d, now_s) for d in self.drives if d.configured]
            self.cycles += 1
        frames.append((ob.SYNC_ID, b""))
        msgs = [can.Message(arbitration_id=cob_id, data=data, is_extended_id=False) for cob_id, data in frames]
        many = getattr(self.bus, "send_many", None)
        if many is not None:  # the bridge: the whole cycle in one write, the gate held for that one write
            with self._gate:
                if self._epoch == epoch:
                    self._send("the cycle's RPDOs and SYNC", lambda: many(msgs))
            self._beat(now_s)
            return
        for m in msgs:
            with self._gate:
                if self._epoch != epoch:
                    break  # a quick stop went out meanwhile: this cycle's frames are stale
                self._send(f"frame 0x{m.arbitration_id:03X}", lambda m=m: self.bus.send(m))
        self._beat(now_s)

    def _beat(self, now_s: float) -> None:
        if self._heartbeat.due(now_s):
            self._send("heartbeat", lambda: self.network.send_message(
                ob.HEARTBEAT_BASE + self.cfg.master_node_id, bytes([ob.NMT_OPERATIONAL])))

    def _command(self, d: _Drive, now_s: float) -> tuple[int, bytes]:
        """Build one drive's RPDO1 for this cycle (under the lock): (COB-ID, data)."""
        state = d.state
        last_seen = max(d.last_tpdo_s or -math.inf, d.last_heartbeat_s or -math.inf)
        lost = now_s - last_seen > self.cfg.drive_lost_ms / 1000.0 if math.isfinite(last_seen) else d.lost
        if lost != d.lost:
            d.lost = lost
            (log.warning if lost else log.info)("drive %s (node %d) %s", d.joint.name, d.joint.node_id,
                                                "lost: no TPDO or heartbeat" if lost else "back")
        if state is None:
            cw = controlword(Command.QUICK_STOP)  # not heard yet: whatever it is doing, it must not start
        else:
            cw = self._controlword_for(d, state)
        if state is State.OPERATION_ENABLED:
            d.resets_left = 0  # a later fault waits for a release: it is never reset behind the controller's back
        if state is State.OPERATION_ENABLED and d.sent_rad is not None:
            if d.want_rad is not None:  # no faster than the joint may move, whatever was asked
                step = d.joint.max_velocity_rad_s * self.period_s
                d.sent_rad = d.joint.clamp(d.sent_rad + max(-step, min(step, d.want_rad - d.sent_rad)))
        else:
            d.sent_rad, d.want_rad = d.position_rad, None  # an enable starts at the measured position
        d.last_controlword = cw
        counts = ob.to_counts(d.sent_rad if d.sent_rad is not None else 0.0, d.counts_per_rad)
        return ob.RPDO1_BASE + d.joint.node_id, RPDO1_STRUCT.pack(cw, counts)  # the layout set up: ob.RPDO1_MAP

    def _controlword_for(self, d: _Drive, state: State) -> int:
        command = command_toward(state, d.goal)
        if command is Command.FAULT_RESET:
            if d.resets_left > 0 and not d.last_controlword & CW_FAULT_RESET:
                d.resets_left -= 1
                return CW_FAULT_RESET  # the 0 -> 1 edge of bit 7
            return controlword(Command.DISABLE_VOLTAGE)  # bit 7 low again, so a next reset is an edge
        if command is Command.ENABLE_OPERATION and state is not State.OPERATION_ENABLED and d.position_rad is None:
            command = Command.SWITCH_ON if state is State.SWITCHED_ON else Command.QUICK_STOP  # never enable blind
        return controlword(command) if command is not None else controlword(Command.DISABLE_VOLTAGE)

    def _send(self, what: str, fn: Callable[[], object]) -> None:
        try:
            fn()
        except (can.CanError, OSError, RuntimeError) as err:
            self.send_errors += 1
            self._rlog.warning("send", "CiA 402 master: sending %s failed (%d so far): %s", what,
                               self.send_errors, err)

    def _quick_stop_now(self) -> None:
        """Quick Stop controlwords to every started drive and a SYNC, sent before this returns.

        It takes only the gate (held for one frame at a time by the cycle), never the lock a cycle
        builds under: the goals are set first (plain attribute writes), so a cycle built after this
        point commands the quick stop too, and one built before is dropped at the gate.
        """
        cw = controlword(Command.QUICK_STOP)
        for d in self.drives:
            d.goal, d.want_rad = State.QUICK_STOP_ACTIVE, None
        self._stopped = True
        with self._gate:
            self._epoch += 1
            for d in self.drives:
                if d.configured:
                    x = d.sent_rad if d.sent_rad is not None else (d.position_rad or 0.0)
                    data = RPDO1_STRUCT.pack(cw, ob.to_counts(x, d.counts_per_rad))
                    self._send(f"quick stop of {d.joint.name}",
                               lambda n=d.joint.node_id, data=data: self.network.send_message(ob.RPDO1_BASE + n, data))
            self._send("SYNC", lambda: self.network.send_message(ob.SYNC_ID, b""))  # in force now, not a cycle later
        with self._cond:
            for d in self.drives:
                d.last_controlword = cw

    # -- the controller's side ------------------------------------------------------------------------
    def set_targets(self, targets_rad: Mapping[str, float]) -> int:
        """Ask enabled drives for new positions (rad, clamped to the joint); the number accepted.

        Unknown joints, NaN and infinities are refused (counted in ``rejected_targets``); a drive
        that is not in Operation Enabled (or is being stopped) ignores targets.
        """
        accepted = 0
        with self._cond:
            for name, value in targets_rad.items():
                d = self.by_name.get(name)
                if d is None or not isinstance(value, (int, float)) or not math.isfinite(value):
                    self.rejected_targets += 1
                    self._rlog.warning("target", "CiA 402 master: refused target %r for %r", value, name)
                    continue
                if d.goal is State.OPERATION_ENABLED and d.state is State.OPERATION_ENABLED:
                    d.want_rad = d.joint.clamp(float(value))
                    accepted += 1
        return accepted

    def quick_stop(self) -> None:
        """E-stop: every drive quick-stops now (RPDOs and a SYNC sent before this returns) and holds."""
        self._quick_stop_now()
        log.warning("CiA 402: quick stop on every drive")

    def release(self) -> None:
        """Undo a quick stop or a fault: fault reset, then re-enable at the measured position (never a jump).

        Returns at once; ``wait_states(State.OPERATION_ENABLED, ...)`` waits for the drives.
        """
        with self._cond:
            self._stopped = False
            for d in self.drives:
                d.goal, d.want_rad = State.OPERATION_ENABLED, None
                if d.state in (None, State.FAULT, State.FAULT_REACTION_ACTIVE):
                    d.resets_left = FAULT_RESET_ATTEMPTS  # only a fault there now is reset
        log.info("CiA 402: release, re-enabling every drive")

    def wait_states(self, state: State, timeout_s: float, names: Sequence[str] | None = None) -> None:
        """Wait until the drives (all, or ``names``) report ``state``; Cia402Error naming the others at the deadline."""
        drives = [self.by_name[n] for n in names] if names is not None else self.drives
        end = time.monotonic() + timeout_s
        with self._cond:
            while True:
                behind = [d for d in drives if d.state is not state]
                if not behind:
                    return
                left = end - time.monotonic()
                if left <= 0:
                    detail = ", ".join(
                        f"{d.joint.name} (node {d.joint.node_id}): {d.state.value if d.state else 'not heard'}"
                        + (f", last EMCY 0x{d.last_emcy.code:04X}" if d.last_emcy and d.last_emcy.code else "")
                        for d in behind)
                    raise Cia402Error(f"{len(behind)} drive(s) not in {state.value} after {timeout_s:g} s: {detail}")
                self._cond.wait(min(left, 0.1))

    def snapshot(self) -> list[_Drive]:
        """A copy of every drive's record, taken under the lock (for a caller's own bookkeeping)."""
        with self._cond:
            return [copy.copy(d) for d in self.drives]

    def states(self) -> dict[str, State | None]:
        with self._cond:
            return {d.joint.name: d.state for d in self.drives}

    def measured(self) -> dict[str, float | None]:
        """Each joint's position actual (rad) from its last TPDO1."""
        with self._cond:
            return {d.joint.name: d.position_rad for d in self.drives}

    def velocities(self) -> dict[str, float | None]:
        with self._cond:
            return {d.joint.name: d.velocity_rad_s for d in self.drives}

    def sent(self) -> dict[str, float | None]:
        """The target position (rad) last sent to each drive."""
        with self._cond:
            return {d.joint.name: d.sent_rad for d in self.drives}

    def report(self) -> dict[str, object]:
        """The whole picture: each drive's state, position, liveness and last EMCY; frame counters."""
        with self._cond:
            drives = {d.joint.name: {"node": d.joint.node_id, "state": d.state.value if d.state else None,
                                     "configured": d.configured,
                                     "statusword": None if d.statusword is None else f"0x{d.statusword:04X}",
                                     "position_rad": d.position_rad, "lost": d.lost, "goal": d.goal.value,
                                     "last_emcy": None if d.last_emcy is None else f"0x{d.last_emcy.code:04X}"}
                      for d in self.drives}
            return {"drives": drives, "cycles": self.cycles, "frames": self.frames, "rejected": self.rejected,
                    "implausible": self.implausible,
                    "foreign": self.foreign, "ignored": self.ignored, "rejected_targets": self.rejected_targets,
                    "send_errors": self.send_errors, "reasons": dict(self.reasons)}

