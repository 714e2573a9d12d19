"""Config section for the CiA 402 drives on the servo bus (``common/can/cia402/master.py``)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from common.config import _fields as f
from common.joints import JOINTS

#: Drive counts per radian of the joint: a 19-bit absolute encoder on the joint's output shaft.
DEFAULT_COUNTS_PER_RAD = (1 << 19) / (2.0 * math.pi)
#: The drives' heartbeat consumer time may not exceed this (ms): a lost master stops the arm within it.
MAX_CONSUMER_MS = 100


@dataclass
class Cia402Config:
    """SYNC rate, heartbeats and the drive units of the joints' CiA 402 drives."""

    #: The master's node ID (its heartbeat is 0x700 + this); not a joint's.
    master_node_id: int = 127
    #: SYNC and command rate (Hz): one RPDO per drive and one SYNC per cycle.
    sync_rate_hz: float = 100.0
    #: The master's heartbeat period (ms), sent from its command loop, so a stalled loop stops beating.
    master_heartbeat_ms: int = 20
    #: The drives' heartbeat consumer time (0x1016, ms): no master heartbeat for this long -> quick stop.
    #: 4.5 master heartbeats: a stall of the motion process, the bridge or the sim shorter than that is
    #: ridden out; longer, the arm stops.
    consumer_heartbeat_ms: int = 90
    #: The drives' own heartbeat period (0x1017, ms).
    drive_heartbeat_ms: int = 100
    #: A drive with no TPDO and no heartbeat for this long is reported lost (ms).
    drive_lost_ms: int = 300
    #: TPDO1 (statusword + position actual) goes out on every n-th SYNC (its transmission type, 1..240):
    #: 50 Hz at the default rate, as the Hubot protocol's JointState (a statusword change goes out at once).
    position_every_n_sync: int = 2
    #: TPDO2 (velocity actual) goes out on every n-th SYNC (its transmission type, 1..240): 10 Hz at the
    #: default rate. The controller commands positions and reads velocities only for the state it reports.
    velocity_every_n_sync: int = 10
    #: Drive counts per radian, one per joint in common.joints.JOINTS order (head_pan .. l_gripper).
    counts_per_rad: list[float] = field(default_factory=lambda: [DEFAULT_COUNTS_PER_RAD] * len(JOINTS))
    #: Following error window (0x6065, rad): a joint this far behind its set-point for 0x6066 faults; 0 = off.
    following_error_rad: float = 0.5
    #: Time allowed to bring every drive to Operation Enabled at start (s).
    startup_timeout_s: float = 5.0
    #: An SDO request (the set-up at start) without an answer for this long is retried once, then fails (s).
    sdo_timeout_s: float = 0.5

    def __post_init__(self) -> None:
        s = "cia402"
        f.number(s, "master_node_id", self.master_node_id, lo=1, hi=127, integer=True)
        joint_ids = {j.node_id for j in JOINTS}
        if self.master_node_id in joint_ids:
            f.fail(s, "master_node_id", self.master_node_id,
                   f"is a joint drive's node ID ({', '.join(str(i) for i in sorted(joint_ids))} are taken)")
        f.number(s, "sync_rate_hz", self.sync_rate_hz, lo=10.0, hi=1000.0)
        f.number(s, "master_heartbeat_ms", self.master_heartbeat_ms, lo=1, hi=1000, integer=True)
        f.number(s, "consumer_heartbeat_ms", self.consumer_heartbeat_ms, lo=1, hi=MAX_CONSUMER_MS, integer=True)
        if self.consumer_heartbeat_ms < 2 * self.master_heartbeat_ms:
            f.fail(s, "consumer_heartbeat_ms", self.consumer_heartbeat_ms,
                   f"must be at least twice master_heartbeat_ms ({self.master_heartbeat_ms}), or one late "
                   f"heartbeat stops the arm")
        period_ms = 1000.0 / self.sync_rate_hz
        if self.master_heartbeat_ms < period_ms:
            f.fail(s, "master_heartbeat_ms", self.master_heartbeat_ms,
                   f"must be >= the SYNC period ({period_ms:g} ms): the heartbeat goes out from the command loop")
        f.number(s, "drive_heartbeat_ms", self.drive_heartbeat_ms, lo=10, hi=10000, integer=True)
        f.number(s, "drive_lost_ms", self.drive_lost_ms, lo=1, hi=60000, integer=True)
        if self.drive_lost_ms <= self.drive_heartbeat_ms:
            f.fail(s, "drive_lost_ms", self.drive_lost_ms,
                   f"must be longer than drive_heartbeat_ms ({self.drive_heartbeat_ms})")
        f.number(s, "position_every_n_sync", self.position_every_n_sync, lo=1, hi=240, integer=True)
        f.number(s, "velocity_every_n_sync", self.velocity_every_n_sync, lo=1, hi=240, integer=True)
        if not isinstance(self.counts_per_rad, list) or len(self.counts_per_rad) != len(JOINTS):
            f.fail(s, "counts_per_rad", self.counts_per_rad,
                   f"must be a list of {len(JOINTS)} numbers, one per joint ({', '.join(j.name for j in JOINTS)})")
        for j, c in zip(JOINTS, self.counts_per_rad):
            f.number(s, f"counts_per_rad ({j.name})", c, lo=0.0, lo_open=True, hi=1e9)
            reach = max(abs(j.lower_rad), abs(j.upper_rad)) * c
            if reach >= 2 ** 31:
                f.fail(s, f"counts_per_rad ({j.name})", c,
                       f"puts the joint's limit at {reach:.0f} counts, beyond INTEGER32 (0x607A)")
        f.number(s, "following_error_rad", self.following_error_rad, lo=0.0, hi=6.3)
        f.number(s, "startup_timeout_s", self.startup_timeout_s, lo=0.1, hi=120.0)
        f.number(s, "sdo_timeout_s", self.sdo_timeout_s, lo=0.01, hi=10.0)

    def counts_per_rad_of(self, name: str) -> float:
        """The counts per radian of one joint, by name."""
        for j, c in zip(JOINTS, self.counts_per_rad):
            if j.name == name:
                return float(c)
        raise KeyError(f"no joint {name!r} in common.joints.JOINTS")
