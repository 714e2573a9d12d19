"""One sim joint as a CiA 402 drive: its CANopen node, its state and limits, and its set-point generator.

``sim/cia402_drive.py`` runs twelve of these on the bus.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import canopen

from common.can.cia402 import objects as ob
from common.can.cia402.states import State, statusword
from common.joints import Joint


class DriveNode(canopen.LocalNode):
    """A LocalNode whose heartbeat is sent by the drive's loop (``tick``), not by a timer thread per node.

    canopen's NmtSlave would start a python-can periodic task per node; beating from the control
    loop means a stalled drive loop also stops its heartbeat, as on a real drive.
    """

    def __init__(self, node_id: int, od: canopen.ObjectDictionary) -> None:
        super().__init__(node_id, od)
        self.heartbeat_period_s = 0.0
        self.nmt.start_heartbeat = self._set_heartbeat
        self.nmt.stop_heartbeat = lambda: self._set_heartbeat(0)
        self.nmt.update_heartbeat = lambda: None

    def _set_heartbeat(self, period_ms: int) -> None:
        self.heartbeat_period_s = period_ms / 1000.0


@dataclass
class JointDrive:
    """One joint's drive: its node, CiA 402 state, set-point generator and heartbeat consumer."""

    joint: Joint
    node: DriveNode
    counts_per_rad: float
    state: State = State.NOT_READY_TO_SWITCH_ON
    mode: int = 0  # 0x6061
    #: The set-point generator: the position the joint's servo loop is told (rad) and its velocity.
    position_rad: float = 0.0
    velocity_rad_s: float = 0.0
    #: The CSP target of the last SYNC (rad, clamped); None: hold.
    target_rad: float | None = None
    measured_rad: float = 0.0
    measured_velocity_rad_s: float = 0.0
    last_controlword: int = 0
    error_code: int = 0
    error_register: int = 0
    internal_limit: bool = False
    following_error: bool = False
    following_since_s: float | None = None
    #: Heartbeat consumer (0x1016): whose heartbeat, how long it may be silent, when it was last heard.
    master_id: int = 0
    consumer_s: float = 0.0
    master_seen_s: float | None = None
    master_lost: bool = False
    #: From the master's last heartbeat to the quick stop, on the drive's clock (s), at the last loss.
    lost_after_s: float | None = None
    next_heartbeat_s: float | None = None
    sync_count: int = 0
    sent_statusword: int | None = None
    #: Transition numbers taken, in order (CiA 402 numbering).
    transitions: list[int] = field(default_factory=list)
    #: Object values written by SDO, decoded, (index, subindex) -> value; the EDS default otherwise.
    params: dict[tuple[int, int], int] = field(default_factory=dict)
    pending_fault: int | None = None

    @property
    def statusword(self) -> int:
        return statusword(self.state, internal_limit=self.internal_limit, following_error=self.following_error,
                          target_reached=self.target_rad is not None and abs(self.position_rad - self.target_rad) < 1e-6)

    def param(self, index: int, sub: int = 0) -> int:
        if (index, sub) in self.params:
            return self.params[index, sub]
        obj = self.node.object_dictionary[index]
        if not isinstance(obj, canopen.objectdictionary.ODVariable):
            obj = obj[sub]
        return obj.default

    def _limit(self, own: float, index: int) -> float:
        raw = self.param(index)
        return min(own, raw / self.counts_per_rad) if raw else own

    @property
    def max_velocity_rad_s(self) -> float:
        """The joint's speed, lower if the master set 0x607F lower."""
        return self._limit(self.joint.max_velocity_rad_s, ob.MAX_PROFILE_VELOCITY)

    @property
    def max_acceleration_rad_s2(self) -> float:
        return self._limit(self.joint.max_acceleration_rad_s2, ob.MAX_ACCELERATION)

    @property
    def quick_stop_deceleration_rad_s2(self) -> float:
        """0x6085 within the joint's acceleration limit: a quick stop never brakes harder than the joint may."""
        return self._limit(self.joint.max_acceleration_rad_s2, ob.QUICK_STOP_DECELERATION)

    @property
    def limits_rad(self) -> tuple[float, float]:
        """The joint's range, narrowed by the software position limits (0x607D) when the master set them."""
        lo, hi = self.param(ob.SOFTWARE_POSITION_LIMIT, 1), self.param(ob.SOFTWARE_POSITION_LIMIT, 2)
        lower, upper = self.joint.lower_rad, self.joint.upper_rad
        if lo < hi:
            lower, upper = max(lower, lo / self.counts_per_rad), min(upper, hi / self.counts_per_rad)
        return lower, upper


def follow(p: float, v: float, target: float, vmax: float, amax: float, dt: float) -> tuple[float, float]:
    """One step of the set-point toward ``target`` within ``vmax`` and ``amax`` (stops at the target)."""
    e = target - p
    if abs(v) <= amax * dt and abs(e) <= 0.5 * amax * dt * dt:
        return target, 0.0  # arrived: stopping from here is within one step's acceleration
    # The fastest speed from which steps of dt at amax still stop at the target (the discrete v = sqrt(2 a e)).
    a_dt = amax * dt
    v_stop = a_dt * (math.sqrt(0.25 + 2.0 * abs(e) / (a_dt * dt)) - 0.5)
    v_want = math.copysign(min(vmax, v_stop), e)
    v_new = v + max(-a_dt, min(a_dt, v_want - v))
    p_new = p + 0.5 * (v + v_new) * dt
    if (target - p_new) * e < 0.0 and abs(v) <= a_dt:
        return target, 0.0  # would pass the target at a speed it may stop from in one step
    return p_new, v_new


def ramp_down(p: float, v: float, decel: float, dt: float) -> tuple[float, float]:
    """One step of braking to rest at ``decel``."""
    v_new = v - math.copysign(min(abs(v), decel * dt), v)
    return p + 0.5 * (v + v_new) * dt, v_new
