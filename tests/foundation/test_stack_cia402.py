"""The stack's servo checks on CiA 402 (``can.protocol = cia402``): real processes over the CAN bridge.

The same checks as ``test_stack.py`` and ``test_failures.py`` make on the Hubot protocol, read from
the bus: the drives come up and the arm moves, the e-stop quick-stops every drive across processes
and the release re-enables them, and ``kill -9`` of motion quick-stops every drive on its
heartbeat consumer (EMCY 0x8130), timed on the drives' own clock.
"""
from __future__ import annotations

import struct
import subprocess
import sys
import time

import pytest
import zenoh

from common.can import protocol as proto
from common.can.cia402 import objects as ob
from common.can.cia402.states import State, decode_statusword
from common.joints import BY_NAME, JOINTS
from helpers import wait_for
from stack import Stack

pytestmark = pytest.mark.slow
ENABLE_OPERATION = 0x0F
PITCH = BY_NAME["r_shoulder_pitch"]


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    s = Stack(tmp_path_factory.mktemp("stack-cia402"), motion_args=["--diagnostic", "wave"],
              extra=["--set", "can.protocol=cia402"])
    yield s
    codes = s.close()
    assert codes["sim"] == 0 and codes["canbus"] == 0, codes


def statuses(stack, since_s: float) -> dict[int, State]:
    """Each drive's last state in its TPDO1s since ``since_s``."""
    out = {}
    for _, m in stack.monitor.snapshot(since_s):
        n = m.arbitration_id - ob.TPDO1_BASE
        if 1 <= n <= len(JOINTS) and len(m.data) == 6:
            out[n] = decode_statusword(struct.unpack_from("<H", m.data)[0])
    return out


def all_drives_in(stack, state: State, since_s: float) -> bool:
    s = statuses(stack, since_s)
    return len(s) == len(JOINTS) and all(v is state for v in s.values())


def hubot_cli(stack, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hubot.cli", *args, "--connect", f"tcp/127.0.0.1:{stack.zenoh_port}"],
                          capture_output=True, text=True, timeout=60)


def test_the_drives_come_up_and_the_wave_moves_the_arm(stack):
    wait_for(lambda: all_drives_in(stack, State.OPERATION_ENABLED, time.monotonic() - 0.5), 60,
             "every drive in Operation Enabled on the bus")
    counts = stack.cfg.cia402.counts_per_rad_of(PITCH.name)

    def pitch_rad():
        frames = [m for _, m in stack.monitor.snapshot(time.monotonic() - 0.5)
                  if m.arbitration_id == ob.TPDO1_BASE + PITCH.node_id and len(m.data) == 6]
        return struct.unpack_from("<i", frames[-1].data, 2)[0] / counts if frames else None
    wait_for(lambda: (x := pitch_rad()) is not None and abs(x - 1.2) < 0.02, 30,
             "r_shoulder_pitch's position actual at the wave's 1.2 rad")
    motion = stack.state("motion")
    assert motion["bus"]["protocol"] == "cia402"
    assert {j["drive_state"] for j in motion["joints"].values()} == {State.OPERATION_ENABLED.value}
    # Only the wheels and the EStop speak the Hubot protocol now, and they still decode with the DBC.
    t0 = time.monotonic()
    wait_for(lambda: len(stack.monitor.snapshot(t0)) > 500, 30, "500 frames")
    hubot = [m for _, m in stack.monitor.snapshot(t0) if m.arbitration_id in proto.WHEEL_FRAME_IDS]
    assert hubot and all(proto.decode(m).node_id in proto.WHEEL_NODES for m in hubot
                         if m.arbitration_id != proto.ESTOP_ID)


def test_estop_quick_stops_every_drive_across_processes_and_the_release_reenables_them(stack):
    wait_for(lambda: all_drives_in(stack, State.OPERATION_ENABLED, time.monotonic() - 0.5), 60, "drives enabled")
    engaged = hubot_cli(stack, "estop", "engage")
    assert engaged.returncode == 0 and engaged.stdout.strip() == "estop=true", engaged.stderr
    t0 = time.monotonic()
    wait_for(lambda: all_drives_in(stack, State.QUICK_STOP_ACTIVE, t0), 10, "every drive in Quick Stop Active")
    latched_at = time.monotonic()
    time.sleep(0.3)  # a window in which no enable may get through
    enables = [m for _, m in stack.monitor.snapshot(latched_at)
               if ob.RPDO1_BASE < m.arbitration_id <= ob.RPDO1_BASE + len(JOINTS) and len(m.data) == 6
               and struct.unpack_from("<H", m.data)[0] == ENABLE_OPERATION]
    assert enables == [], "the motion process kept enabling drives under e-stop"
    status = hubot_cli(stack, "status")
    assert "drives   Quick Stop Active: all" in status.stdout, status.stdout
    stack.session.put(stack.keys.motion_estop, "release", congestion_control=zenoh.CongestionControl.BLOCK)
    t1 = time.monotonic()
    wait_for(lambda: all_drives_in(stack, State.OPERATION_ENABLED, t1), 20, "every drive enabled again")


def test_kill9_of_motion_quick_stops_every_drive_within_its_consumer_time(stack):
    wait_for(lambda: all_drives_in(stack, State.OPERATION_ENABLED, time.monotonic() - 0.5), 60, "drives enabled")
    stack.procs["motion"].kill9()
    t0 = time.monotonic()
    wait_for(lambda: all_drives_in(stack, State.QUICK_STOP_ACTIVE, t0), 10, "every drive in Quick Stop Active")

    def emcy_8130() -> set[int]:
        return {m.arbitration_id - ob.EMCY_BASE for _, m in stack.monitor.snapshot(t0 - 1.0)
                if ob.EMCY_BASE < m.arbitration_id <= ob.EMCY_BASE + len(JOINTS) and len(m.data) == 8
                and struct.unpack_from("<H", m.data)[0] == ob.EMCY_HEARTBEAT_LOST}
    wait_for(lambda: emcy_8130() == {j.node_id for j in JOINTS}, 10, "EMCY 0x8130 from every drive")
    sim = stack.state("sim")
    lost = {n: s["lost_after_ms"] for n, s in sim["servos"].items() if "lost_after_ms" in s}
    assert len(lost) == len(JOINTS) and all(s["master_lost"] for n, s in sim["servos"].items() if n in lost)
    consumer = stack.cfg.cia402.consumer_heartbeat_ms
    print(f"\nquick stop after kill -9 of motion, on the drives' clock: worst {max(lost.values()):.1f} ms "
          f"(consumer time {consumer} ms)")
    # On the drives' own clock: never before the consumer time ran out, and within one drive tick of it.
    assert all(consumer <= ms <= consumer + 20 for ms in lost.values()), lost
