"""The CiA 402 facts both ends share: COB-IDs, object indices, PDO layouts, EMCY codes and units.

A frame is checked against these before the ``canopen`` package sees it (it would raise deep
inside on a short frame), so a malformed frame is refused with a reason and counted.
"""
from __future__ import annotations

import math
from pathlib import Path

import can

#: The object dictionary of one joint drive.
EDS_PATH = Path(__file__).resolve().parent / "joint_drive.eds"

# --- COB-IDs (CiA 301 pre-defined connection set; n = node ID) ---------------------------------
NMT_ID = 0x000
SYNC_ID = 0x080
EMCY_BASE = 0x080
TPDO1_BASE = 0x180
TPDO2_BASE = 0x280
RPDO1_BASE = 0x200
SDO_TX_BASE = 0x580  # server -> client (the drive answers)
SDO_RX_BASE = 0x600  # client -> server (the master asks)
HEARTBEAT_BASE = 0x700

# --- objects --------------------------------------------------------------------------------------
DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
CONSUMER_HEARTBEAT = 0x1016
PRODUCER_HEARTBEAT = 0x1017
ABORT_CONNECTION_OPTION = 0x6007
ERROR_CODE = 0x603F
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
QUICK_STOP_OPTION = 0x605A
MODES_OF_OPERATION = 0x6060
MODES_OF_OPERATION_DISPLAY = 0x6061
POSITION_ACTUAL = 0x6064
FOLLOWING_ERROR_WINDOW = 0x6065
FOLLOWING_ERROR_TIMEOUT = 0x6066
VELOCITY_ACTUAL = 0x606C
TARGET_POSITION = 0x607A
SOFTWARE_POSITION_LIMIT = 0x607D
MAX_PROFILE_VELOCITY = 0x607F
QUICK_STOP_DECELERATION = 0x6085
MAX_ACCELERATION = 0x60C5
SUPPORTED_DRIVE_MODES = 0x6502

#: Device type 0x1000: profile 402 in the low 16 bits.
PROFILE_402 = 0x0192
#: Modes of operation (0x6060): Cyclic Synchronous Position, and its bit in 0x6502.
MODE_CSP = 8
CSP_SUPPORTED_BIT = 1 << 7
#: Abort connection option code (0x6007) the master asks for: quick stop on a lost master.
ABORT_QUICK_STOP = 3
#: Quick stop option code (0x605A): ramp down on the quick stop deceleration and stay in Quick Stop Active.
QUICK_STOP_AND_HOLD = 6
#: 0x6065 value that switches following error monitoring off.
FOLLOWING_ERROR_OFF = 0xFFFFFFFF

# --- PDO layouts (object, bits): what the master maps and the drive's EDS defaults -------------------
RPDO1_MAP: tuple[tuple[int, int], ...] = ((CONTROLWORD, 16), (TARGET_POSITION, 32))
TPDO1_MAP: tuple[tuple[int, int], ...] = ((STATUSWORD, 16), (POSITION_ACTUAL, 32))
TPDO2_MAP: tuple[tuple[int, int], ...] = ((VELOCITY_ACTUAL, 32),)
#: Transmission type "synchronous, every SYNC".
SYNC_EVERY = 1

# --- NMT -----------------------------------------------------------------------------------------
NMT_OPERATIONAL = 0x05
#: Heartbeat states (CiA 301 table 54) a heartbeat frame may carry.
HEARTBEAT_STATES = {0x00: "boot-up", 0x04: "stopped", 0x05: "operational", 0x7F: "pre-operational"}
#: NMT command specifiers (CiA 301 table 52).
NMT_COMMANDS = {0x01: "start", 0x02: "stop", 0x80: "enter pre-operational", 0x81: "reset node",
                0x82: "reset communication"}

# --- EMCY (CiA 301 table 21, CiA 402 table "error codes") -------------------------------------
EMCY_HEARTBEAT_LOST = 0x8130  # life guard error or heartbeat error
EMCY_FOLLOWING_ERROR = 0x8611
EMCY_DEVICE_HARDWARE = 0x5000
#: Error register (0x1001) bits.
ERR_GENERIC = 0x01
ERR_COMMUNICATION = 0x10
ERR_DEVICE_PROFILE = 0x20


def pdo_bytes(layout: tuple[tuple[int, int], ...]) -> int:
    """The data length of a PDO with this mapping."""
    return sum(bits for _, bits in layout) // 8


def to_counts(angle_rad: float, counts_per_rad: float) -> int:
    """An angle as drive counts (INTEGER32), rounded; ValueError for NaN, infinity or out of range."""
    if not math.isfinite(angle_rad):
        raise ValueError(f"angle {angle_rad!r} rad is not a finite number")
    counts = round(angle_rad * counts_per_rad)
    if not -(1 << 31) <= counts < (1 << 31):
        raise ValueError(f"angle {angle_rad} rad is {counts} counts, outside INTEGER32")
    return counts


def frame_problem(msg: can.Message) -> str | None:
    """What makes a frame unusable for CANopen here (error, remote, extended or FD frame), or None."""
    if msg.is_error_frame:
        return "error frame"
    if msg.is_remote_frame:
        return "remote frame (RTR is not used)"
    if msg.is_extended_id:
        return "extended (29-bit) ID"
    if msg.is_fd:
        return "CAN FD frame"
    return None
