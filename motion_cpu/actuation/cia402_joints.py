"""The joints as CiA 402 drives, for :class:`~motion_cpu.actuation.servo_driver.ServoDriver` (``can.protocol = cia402``).

The driver keeps its one command loop, limiter and safety; this link carries the joints'
side of it over CANopen with :class:`~common.can.cia402.master.Cia402Master`: every frame that
is not one of the Hubot protocol's (the wheels and the EStop, ``proto.WHEEL_FRAME_IDS``) goes
to the master; each cycle the driver's limited targets go out as RPDOs and a SYNC; the drives'
TPDOs and heartbeats feed the driver's ``JointHealth``; an EMCY is an event and a safe hold; a
TPDO1 that jumps faster than the joint is refused, an event and a safe hold; a frame on the
master's own COB-IDs is an attack. docs/can.md, "The two protocols in the driver".
"""
from __future__ import annotations

import dataclasses
import logging
from typing import Callable, Mapping

import can

from common.can import protocol as proto
from common.can.cia402 import objects as ob
from common.can.cia402.master import Cia402Master, EmcyEvent
from common.can.cia402.states import State
from common.config.cia402 import Cia402Config
from motion_cpu.actuation import bus_watch as bw
from motion_cpu.actuation.safety import Safety

log = logging.getLogger(__name__)


class Cia402Joints:
    """The joint drives of one bus: frames in, targets out on the driver's cycle, health back."""

    def __init__(self, bus: can.BusABC, cfg: Cia402Config, command_rate_hz: float, safety: Safety,
                 events: Callable[..., None], on_foreign: Callable[[str, str], None]) -> None:
        # One loop, one clock: SYNC goes out from the driver's command cycle, at can.command_rate_hz.
        self.cfg = dataclasses.replace(cfg, sync_rate_hz=command_rate_hz)
        self.safety, self.events, self._on_foreign = safety, events, on_foreign
        self.master = Cia402Master(bus, self.cfg, on_emcy=self._emcy, on_foreign=self._foreign,
                                   on_forged=self._forged)
        self.emcy_frames = 0

    def start(self) -> Cia402Joints:
        self.master.start_in_background()
        return self

    def close(self) -> None:
        """Quick-stop every drive (they hold where they are) and stop the bring-up."""
        self.master.close(quick_stop=True)

    @staticmethod
    def owns(arbitration_id: int) -> bool:
        """Every frame that is not the Hubot protocol's (wheels, EStop) is the drives' or a stranger's."""
        return arbitration_id not in proto.WHEEL_FRAME_IDS

    def handle(self, msg: can.Message, now_s: float) -> None:
        self.master.handle(msg, now_s)

    # -- the cycle --------------------------------------------------------------------------------
    def refresh(self, health: Mapping[int, bw.JointHealth]) -> None:
        """Copy what the drives last reported into the driver's health (before its liveness check)."""
        for d in self.master.snapshot():
            h = health[d.joint.node_id]
            seen = [t for t in (d.last_tpdo_s, d.last_heartbeat_s) if t is not None]
            h.last_heartbeat_s = max(seen) if seen else None
            h.last_state_s = d.last_tpdo_s
            h.position_rad = d.position_rad
            h.velocity_rad_s = d.velocity_rad_s
            h.drive_state = d.state.value if d.state is not None else None
            h.drive_enabled = d.configured and d.state is State.OPERATION_ENABLED
            h.hold_rad = d.sent_rad if h.drive_enabled else None
            h.estop_latched = d.state is State.QUICK_STOP_ACTIVE
            h.watchdog_hold = not h.drive_enabled
            h.heartbeat_state = h.drive_state or ("not set up" if not d.configured else "not heard")
            h.last_emcy = None if d.last_emcy is None else f"0x{d.last_emcy.code:04X}"

    def command(self, targets_rad: Mapping[str, float], now_s: float) -> int:
        """The limited targets of the enabled joints, then this period's RPDOs and SYNC; how many were taken."""
        accepted = self.master.set_targets(targets_rad) if targets_rad else 0
        self.master.cycle(now_s)
        return accepted

    def idle(self, now_s: float) -> None:
        """A period without targets (e-stop): the quick-stop controlwords, SYNC and heartbeat still go out."""
        self.master.cycle(now_s)

    # -- e-stop -----------------------------------------------------------------------------------
    def quick_stop(self) -> None:
        self.master.quick_stop()

    def release(self) -> None:
        self.master.release()

    # -- evidence ---------------------------------------------------------------------------------
    def _emcy(self, e: EmcyEvent) -> None:
        self.emcy_frames += 1
        self.events("emcy", key=e.code, joints=[e.joint], node=e.node_id, code=f"0x{e.code:04X}",
                    register=f"0x{e.register:02X}", description=e.description)
        # 0x0000 is the drive's "error reset"; 0x8130, our own heartbeat late, and the drive has quick-stopped
        # by itself (it is re-enabled at rest, the limiter restarts there). Any other code is a drive fault.
        if e.code not in (0, ob.EMCY_HEARTBEAT_LOST):
            self.safety.forged("emcy", f"EMCY 0x{e.code:04X} ({e.description}) from {e.joint}")

    def _forged(self, joint: str, why: str) -> None:
        """A TPDO1 no drive can have sent (a jump, or out of range): not taken, an event and a safe hold."""
        self.safety.forged("forged_state", f"forged TPDO1 of {joint}")
        self.events("forged_state", joints=[joint], reason=why)

    def _foreign(self, cid: int, kind: str) -> None:
        self._on_foreign(kind, f"foreign {kind} (0x{cid:03X}) on the bus")

    def report(self) -> dict[str, object]:
        """For the motion state: each drive's CiA 402 state and last EMCY, and the master's counters."""
        r = self.master.report()
        r["emcy_frames"] = self.emcy_frames
        return r

