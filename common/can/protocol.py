"""Encode and decode servo frames with the DBC file ``hubot.dbc``, the single source of truth.

Frame IDs (classic CAN, 11-bit): EStop 0x001; JointState 0x180+node; JointCommand
0x200+node; Heartbeat 0x700+node. See docs/can.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Union

import can
import cantools

from common.errors import CanFrameError
from common.joints import BY_NODE

DBC_PATH = Path(__file__).with_name("hubot.dbc")
ESTOP_ID = 0x001
STATE_BASE = 0x180
COMMAND_BASE = 0x200
HEARTBEAT_BASE = 0x700

#: Heartbeat ``State`` values.
HB_BOOT, HB_OPERATIONAL, HB_WATCHDOG_HOLD, HB_ESTOP = 0, 1, 2, 3
HB_NAMES = {HB_BOOT: "boot", HB_OPERATIONAL: "operational", HB_WATCHDOG_HOLD: "watchdog_hold", HB_ESTOP: "estop"}


@dataclass(frozen=True)
class JointCommandFrame:
    node_id: int
    position_rad: float
    max_velocity_rad_s: float
    counter: int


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
class HeartbeatFrame:
    node_id: int
    state: int
    counter: int


@dataclass(frozen=True)
class EStopFrame:
    engage: bool
    counter: int


Frame = Union[JointCommandFrame, JointStateFrame, HeartbeatFrame, EStopFrame]


@lru_cache(maxsize=1)
def database() -> cantools.database.can.Database:
    """The parsed DBC (loaded once per process)."""
    return cantools.database.load_file(str(DBC_PATH), strict=True)


def _msg(kind: str, node_id: int):
    return database().get_message_by_frame_id({"cmd": COMMAND_BASE, "state": STATE_BASE, "hb": HEARTBEAT_BASE}[kind] + node_id)


def _frame(frame_id: int, data: bytes) -> can.Message:
    return can.Message(arbitration_id=frame_id, data=data, is_extended_id=False)


def _quantise(value: float, lo: float, hi: float, what: str) -> float:
    """Reject NaN/inf and saturate to the signal's DBC range (cantools refuses out-of-range values)."""
    if not math.isfinite(value):
        raise CanFrameError(f"{what} = {value!r}: must be a finite number")
    return min(max(value, lo), hi)


def encode_command(node_id: int, position_rad: float, max_velocity_rad_s: float, counter: int) -> can.Message:
    """A JointCommand frame; NaN raises CanFrameError (the caller clamps to joint limits first)."""
    if node_id not in BY_NODE:
        raise CanFrameError(f"JointCommand: unknown node {node_id}")
    data = _msg("cmd", node_id).encode({
        "Position": _quantise(position_rad, -3.2768, 3.2767, "JointCommand.Position"),
        "MaxVelocity": _quantise(max_velocity_rad_s, 0.0, 65.535, "JointCommand.MaxVelocity"),
        "Counter": counter & 0xFF,
    })
    return _frame(COMMAND_BASE + node_id, data)


def encode_state(node_id: int, position_rad: float, velocity_rad_s: float, *, watchdog_hold: bool,
                 estop_latched: bool, clamped: bool, counter: int) -> can.Message:
    """A JointState frame as a servo sends it."""
    data = _msg("state", node_id).encode({
        "Position": _quantise(position_rad, -3.2768, 3.2767, "JointState.Position"),
        "Velocity": _quantise(velocity_rad_s, -32.768, 32.767, "JointState.Velocity"),
        "WatchdogHold": int(watchdog_hold), "EStopLatched": int(estop_latched), "Clamped": int(clamped),
        "Counter": counter & 0xFF,
    })
    return _frame(STATE_BASE + node_id, data)


def encode_heartbeat(node_id: int, state: int, counter: int) -> can.Message:
    return _frame(HEARTBEAT_BASE + node_id, _msg("hb", node_id).encode({"State": state, "Counter": counter & 0xFF}))


def encode_estop(engage: bool, counter: int) -> can.Message:
    data = database().get_message_by_frame_id(ESTOP_ID).encode({"Engage": int(engage), "Counter": counter & 0xFF})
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
        spec = database().get_message_by_frame_id(fid)
    except KeyError:
        raise CanFrameError(f"unknown frame ID 0x{fid:03X}") from None
    data = bytes(msg.data)
    if len(data) != spec.length:
        raise CanFrameError(f"{spec.name}: {len(data)} data bytes, expected {spec.length}")
    try:
        sig = spec.decode(data, decode_choices=False, scaling=True)
    except Exception as err:  # cantools raises several types for bad data
        raise CanFrameError(f"{spec.name}: cannot decode {data.hex()} ({err})") from None
    if fid == ESTOP_ID:
        return EStopFrame(engage=bool(sig["Engage"]), counter=int(sig["Counter"]))
    base, node = fid & 0x780, fid & 0x07F
    if base == COMMAND_BASE:
        return JointCommandFrame(node, float(sig["Position"]), float(sig["MaxVelocity"]), int(sig["Counter"]))
    if base == STATE_BASE:
        return JointStateFrame(node, float(sig["Position"]), float(sig["Velocity"]), bool(sig["WatchdogHold"]),
                               bool(sig["EStopLatched"]), bool(sig["Clamped"]), int(sig["Counter"]))
    if base == HEARTBEAT_BASE:
        if sig["State"] not in HB_NAMES:
            raise CanFrameError(f"{spec.name}: State {sig['State']} is not a known state")
        return HeartbeatFrame(node, int(sig["State"]), int(sig["Counter"]))
    raise CanFrameError(f"frame ID 0x{fid:03X} is in the DBC but not handled")  # pragma: no cover


#: Frames per second on the bus at the given rates, for the load budget (docs/can.md).
def bus_load_fraction(nodes: int, command_hz: float, state_hz: float, heartbeat_hz: float,
                      bitrate: int = 1_000_000, bits_per_frame: int = 135) -> float:
    """Worst-case share of the bus the periodic traffic uses (8-byte frames, 135 bit-times each)."""
    frames_per_s = nodes * (command_hz + state_hz + heartbeat_hz)
    return frames_per_s * bits_per_frame / bitrate
