"""Encode and decode servo frames with the DBC file ``hubot.dbc``, the single source of truth.

Frame IDs (classic CAN, 11-bit), all below 0x080 so none is a CANopen pre-defined one: EStop
0x001; JointCommand/WheelCommand 0x010+node; JointState/WheelState 0x030+node; Heartbeat
0x050+node (priority in that order). Nodes 1-12 are joint servos,
13-14 the drive wheels. Commands and the EStop carry the controller ``Session``. See docs/can.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Union

import can
import cantools

from common.can.dbc_codec import MessageLayout
from common.errors import CanFrameError
from common.joints import JOINTS, WHEELS, Joint

DBC_PATH = Path(__file__).with_name("hubot.dbc")
ESTOP_ID = 0x001
COMMAND_BASE = 0x010
STATE_BASE = 0x030
HEARTBEAT_BASE = 0x050

#: Every node on the bus: the joint servos and the two wheels.
BUS_NODES: dict[int, Joint] = {j.node_id: j for j in (*JOINTS, *WHEELS)}
WHEEL_NODES = frozenset(w.node_id for w in WHEELS)
#: With ``can.protocol = cia402`` the joints are CiA 402 drives (``common/can/cia402``); the Hubot protocol
#: keeps these IDs: the EStop and the wheels' (nodes 13 and 14). None is a CANopen ID, so a CANopen
#: device may have any node ID, 13 and 14 too.
WHEEL_FRAME_IDS = frozenset({ESTOP_ID} | {base + n for n in WHEEL_NODES
                                          for base in (STATE_BASE, COMMAND_BASE, HEARTBEAT_BASE)})
#: Each node frame's (kind base, node) by frame ID.
_BASE_AND_NODE = {base + n: (base, n) for n in BUS_NODES for base in (COMMAND_BASE, STATE_BASE, HEARTBEAT_BASE)}
#: Session 0 means "none": a controller never uses it and a servo never adopts it.
NO_SESSION = 0

#: Heartbeat ``State`` values.
HB_BOOT, HB_OPERATIONAL, HB_WATCHDOG_HOLD, HB_ESTOP = 0, 1, 2, 3
HB_NAMES = {HB_BOOT: "boot", HB_OPERATIONAL: "operational", HB_WATCHDOG_HOLD: "watchdog_hold", HB_ESTOP: "estop"}


@dataclass(frozen=True)
class JointCommandFrame:
    node_id: int
    position_rad: float
    max_velocity_rad_s: float
    counter: int
    session: int


@dataclass(frozen=True)
class WheelCommandFrame:
    node_id: int
    velocity_rad_s: float
    counter: int
    session: int


@dataclass(frozen=True)
class JointStateFrame:
    node_id: int
    position_rad: float
    velocity_rad_s: float
    watchdog_hold: bool
    estop_latched: bool
    clamped: bool
    counter: int


@dataclass(frozen=True)
class WheelStateFrame:
    node_id: int
    velocity_rad_s: float
    watchdog_hold: bool
    estop_latched: bool
    clamped: bool
    counter: int


@dataclass(frozen=True)
class HeartbeatFrame:
    node_id: int
    state: int
    counter: int


@dataclass(frozen=True)
class EStopFrame:
    engage: bool
    counter: int
    session: int


Frame = Union[JointCommandFrame, WheelCommandFrame, JointStateFrame, WheelStateFrame, HeartbeatFrame, EStopFrame]
#: Frames only a controller sends: a controller that sees one on the bus did not send it.
CONTROLLER_FRAMES = (JointCommandFrame, WheelCommandFrame, EStopFrame)


@lru_cache(maxsize=1)
def database() -> cantools.database.can.Database:
    """The parsed DBC (loaded once per process)."""
    return cantools.database.load_file(str(DBC_PATH), strict=True)


@lru_cache(maxsize=None)
def _msg(frame_id: int) -> MessageLayout:
    """The DBC message of this ID, laid out for shift-and-mask coding (KeyError: not in the DBC)."""
    return MessageLayout(database().get_message_by_frame_id(frame_id))


def _frame(frame_id: int, data: bytes) -> can.Message:
    return can.Message(arbitration_id=frame_id, data=data, is_extended_id=False)


def _quantise(value: float, lo: float, hi: float, what: str) -> float:
    """Reject NaN/inf and saturate to the signal's DBC range (cantools refuses out-of-range values)."""
    if not math.isfinite(value):
        raise CanFrameError(f"{what} = {value!r}: must be a finite number")
    return min(max(value, lo), hi)


def _session(session: int) -> int:
    if not isinstance(session, int) or not 0 <= session <= 0xFFFF:
        raise CanFrameError(f"Session = {session!r}: must be an integer 0..65535")
    return session


def _node(node_id: int, wheel: bool, what: str) -> None:
    if node_id not in BUS_NODES or (node_id in WHEEL_NODES) != wheel:
        raise CanFrameError(f"{what}: unknown node {node_id}")


def encode_command(node_id: int, position_rad: float, max_velocity_rad_s: float, counter: int, *,
                   session: int) -> can.Message:
    """A JointCommand frame; NaN raises CanFrameError (the caller clamps to joint limits first)."""
    _node(node_id, False, "JointCommand")
    data = _msg(COMMAND_BASE + node_id).encode({
        "Position": _quantise(position_rad, -3.2768, 3.2767, "JointCommand.Position"),
        "MaxVelocity": _quantise(max_velocity_rad_s, 0.0, 65.535, "JointCommand.MaxVelocity"),
        "Counter": counter & 0xFF, "Session": _session(session),
    })
    return _frame(COMMAND_BASE + node_id, data)


def encode_wheel_command(node_id: int, velocity_rad_s: float, counter: int, *, session: int) -> can.Message:
    """A WheelCommand frame (wheel velocity, rad/s); NaN raises CanFrameError."""
    _node(node_id, True, "WheelCommand")
    data = _msg(COMMAND_BASE + node_id).encode({
        "Velocity": _quantise(velocity_rad_s, -32.768, 32.767, "WheelCommand.Velocity"),
        "Counter": counter & 0xFF, "Session": _session(session),
    })
    return _frame(COMMAND_BASE + node_id, data)


def encode_state(node_id: int, position_rad: float, velocity_rad_s: float, *, watchdog_hold: bool,
                 estop_latched: bool, clamped: bool, counter: int) -> can.Message:
    """A JointState frame as a servo sends it."""
    _node(node_id, False, "JointState")
    data = _msg(STATE_BASE + node_id).encode({
        "Position": _quantise(position_rad, -3.2768, 3.2767, "JointState.Position"),
        "Velocity": _quantise(velocity_rad_s, -32.768, 32.767, "JointState.Velocity"),
        "WatchdogHold": int(watchdog_hold), "EStopLatched": int(estop_latched), "Clamped": int(clamped),
        "Counter": counter & 0xFF,
    })
    return _frame(STATE_BASE + node_id, data)


def encode_wheel_state(node_id: int, velocity_rad_s: float, *, watchdog_hold: bool, estop_latched: bool,
                       clamped: bool, counter: int) -> can.Message:
    """A WheelState frame as a wheel servo sends it."""
    _node(node_id, True, "WheelState")
    data = _msg(STATE_BASE + node_id).encode({
        "Velocity": _quantise(velocity_rad_s, -32.768, 32.767, "WheelState.Velocity"),
        "WatchdogHold": int(watchdog_hold), "EStopLatched": int(estop_latched), "Clamped": int(clamped),
        "Counter": counter & 0xFF,
    })
    return _frame(STATE_BASE + node_id, data)


def encode_heartbeat(node_id: int, state: int, counter: int) -> can.Message:
    if node_id not in BUS_NODES:
        raise CanFrameError(f"Heartbeat: unknown node {node_id}")
    return _frame(HEARTBEAT_BASE + node_id, _msg(HEARTBEAT_BASE + node_id).encode({"State": state, "Counter": counter & 0xFF}))


def encode_estop(engage: bool, counter: int, *, session: int) -> can.Message:
    data = _msg(ESTOP_ID).encode({"Engage": int(engage), "Counter": counter & 0xFF, "Session": _session(session)})
    return _frame(ESTOP_ID, data)


def decode(msg: can.Message) -> Frame:
    """Decode one frame of the servo protocol; anything else raises CanFrameError saying why."""
    if msg.is_error_frame:
        raise CanFrameError("error frame")
    if msg.is_remote_frame:
        raise CanFrameError(f"remote frame 0x{msg.arbitration_id:X} is not used by this protocol")
    if msg.is_extended_id:
        raise CanFrameError(f"extended ID 0x{msg.arbitration_id:X}: the protocol uses 11-bit IDs")
    if getattr(msg, "is_fd", False):
        raise CanFrameError(f"CAN FD frame 0x{msg.arbitration_id:X}: the protocol uses classic frames")
    fid = msg.arbitration_id
    try:
        spec = _msg(fid)
    except KeyError:
        raise CanFrameError(f"unknown frame ID 0x{fid:03X}") from None
    data = bytes(msg.data)
    if len(data) != spec.length:
        raise CanFrameError(f"{spec.name}: {len(data)} data bytes, expected {spec.length}")
    try:
        sig = spec.decode(data)
    except Exception as err:  # never expected of a right-length frame; kept as a clear error
        raise CanFrameError(f"{spec.name}: cannot decode {data.hex()} ({err})") from None
    if fid == ESTOP_ID:
        return EStopFrame(engage=bool(sig["Engage"]), counter=int(sig["Counter"]), session=int(sig["Session"]))
    base, node = _BASE_AND_NODE[fid]
    wheel = node in WHEEL_NODES
    if base == COMMAND_BASE:
        if wheel:
            return WheelCommandFrame(node, float(sig["Velocity"]), int(sig["Counter"]), int(sig["Session"]))
        return JointCommandFrame(node, float(sig["Position"]), float(sig["MaxVelocity"]), int(sig["Counter"]),
                                 int(sig["Session"]))
    if base == STATE_BASE:
        flags = bool(sig["WatchdogHold"]), bool(sig["EStopLatched"]), bool(sig["Clamped"])
        if wheel:
            return WheelStateFrame(node, float(sig["Velocity"]), *flags, int(sig["Counter"]))
        return JointStateFrame(node, float(sig["Position"]), float(sig["Velocity"]), *flags, int(sig["Counter"]))
    if base == HEARTBEAT_BASE:
        if sig["State"] not in HB_NAMES:
            raise CanFrameError(f"{spec.name}: State {sig['State']} is not a known state")
        return HeartbeatFrame(node, int(sig["State"]), int(sig["Counter"]))
    raise CanFrameError(f"frame ID 0x{fid:03X} is in the DBC but not handled")  # pragma: no cover


#: The servo bus's bit rate (bit/s). Set where the interface comes up, not by the processes:
#: ``BitRate=`` in deploy/networkd/80-hubot-can0.network (a test keeps the two equal).
BUS_BITRATE = 1_000_000


def bus_load_fraction(nodes: int, command_hz: float, state_hz: float, heartbeat_hz: float,
                      bitrate: int = BUS_BITRATE, bits_per_frame: int = 135) -> float:
    """Worst-case share of the bus the periodic traffic uses (8-byte frames, 135 bit-times each)."""
    frames_per_s = nodes * (command_hz + state_hz + heartbeat_hz)
    return frames_per_s * bits_per_frame / bitrate
