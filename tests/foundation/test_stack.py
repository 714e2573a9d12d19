"""Real processes on real buses: the motion process drives the sim over the CAN bridge."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time

import pytest
import zenoh

from common.can import protocol as proto
from common.joints import BY_NAME, JOINTS
from helpers import free_port, wait_for
from stack import Stack, invalid_frames

pytestmark = pytest.mark.slow
# zenoh-cli's script sits beside this interpreter (the venv's bin), which may not be on PATH.
ZENOH_CLI = shutil.which("zenoh", path=os.path.dirname(sys.executable)) or shutil.which("zenoh") or "zenoh"
ZCLI = [ZENOH_CLI, "--mode", "peer", "--cfg", "scouting/multicast/enabled:false"]


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    s = Stack(tmp_path_factory.mktemp("stack"), motion_args=["--diagnostic", "wave"])
    yield s
    codes = s.close()
    assert codes == {"sim": 0, "motion": 0, "canbus": 0}, codes


def zenoh_cli(stack, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*ZCLI, "--connect", f"tcp/127.0.0.1:{stack.zenoh_port}", *args],
                          capture_output=True, text=True, timeout=60)


def test_joint_commands_move_the_sim_and_joint_states_follow(stack):
    pitch = BY_NAME["r_shoulder_pitch"].node_id

    def last(kind):
        frames = [f for _, f in stack.monitor.decoded() if isinstance(f, kind) and f.node_id == pitch]
        return frames[-1] if frames else None
    wait_for(lambda: (c := last(proto.JointCommandFrame)) and abs(c.position_rad - 1.2) < 1e-3, 30,
             "the wave's command for r_shoulder_pitch (1.2 rad)")
    wait_for(lambda: (s := last(proto.JointStateFrame)) and abs(s.position_rad - 1.2) < 0.02, 30,
             "r_shoulder_pitch's JointState to follow the command to 1.2 rad")
    sim = stack.state("sim")
    assert sim["servos"]["r_shoulder_pitch"]["commands"] > 0
    motion = wait_for(lambda: (m := stack.state("motion")) and m["servos_alive"] == len(JOINTS) and m, 20,
                      "every servo's heartbeat in the motion state")
    assert motion["joints"]["r_shoulder_pitch"]["position_rad"] > 1.1


def test_every_frame_on_the_bus_decodes_with_the_dbc(stack):
    t0 = time.monotonic()
    wait_for(lambda: len(stack.monitor.decoded(t0)) > 500, 30, "500 frames")
    frames = [f for _, f in stack.monitor.decoded(t0)]  # decode() raises on any frame outside the DBC
    kinds = {type(f).__name__ for f in frames}
    assert {"JointCommandFrame", "JointStateFrame", "HeartbeatFrame"} <= kinds
    assert {f.node_id for f in frames if isinstance(f, proto.JointStateFrame)} == {j.node_id for j in JOINTS}


def test_thousands_of_malformed_frames_crash_nothing_and_are_counted(stack):
    before_sim = stack.state("sim")["rejected_frames"]
    before_motion = stack.state("motion")["rejected_frames"]
    bad = invalid_frames(3000, seed=7)
    for m in bad:
        stack.monitor.bus.send(m)
    wait_for(lambda: stack.state("sim")["rejected_frames"] - before_sim >= len(bad), 60, "the sim to count every bad frame")
    wait_for(lambda: stack.state("motion")["rejected_frames"] - before_motion >= len(bad), 60, "motion to count them")
    assert stack.state("sim")["rejected_frames"] - before_sim == len(bad)
    for name in ("sim", "motion", "canbus"):
        assert stack.procs[name].proc.poll() is None, f"{name} died:\n{stack.procs[name].output}"
    t0 = time.monotonic()
    wait_for(lambda: any(isinstance(f, proto.JointStateFrame) for _, f in stack.monitor.decoded(t0)), 10,
             "servos still reporting after the flood")


@pytest.mark.parametrize("mode", ["imitation", "interaction", "search", "auto"])
def test_zenoh_cli_puts_each_mode_and_the_state_follows(stack, mode):
    out = zenoh_cli(stack, "put", "-k", stack.keys.motion_mode, "-v", mode)
    assert out.returncode == 0, out.stderr

    def state_mode():
        got = zenoh_cli(stack, "get", "-s", stack.keys.motion_state, "--decoder", "text")
        text = got.stdout.strip()
        if not text:
            return None
        try:  # the first JSON object in what zenoh-cli printed; anything after it is not the state
            state, _ = json.JSONDecoder().raw_decode(text[text.index("{"):])
        except (ValueError, json.JSONDecodeError) as err:
            print(f"zenoh-cli get printed no state ({err}): {text[:200]!r}")
            return None  # asked again until the deadline
        return state if state["mode"] == mode else None
    state = wait_for(state_mode, 30, f"the state to say mode={mode}", step_s=0.2)
    assert state["behaviour"] == ("search" if mode == "auto" else mode)


def test_an_unknown_mode_is_rejected_with_an_event_and_changes_nothing(stack):
    events = []
    sub = stack.session.declare_subscriber(stack.keys.motion_events, lambda s: events.append(json.loads(s.payload.to_bytes())))
    try:
        zenoh_cli(stack, "put", "-k", stack.keys.motion_mode, "-v", "imitation")
        wait_for(lambda: stack.state("motion")["mode"] == "imitation", 20, "mode imitation")
        out = zenoh_cli(stack, "put", "-k", stack.keys.motion_mode, "-v", "dance")
        assert out.returncode == 0
        ev = wait_for(lambda: next((e for e in events if e["type"] == "rejected"), None), 20, "a rejected event")
        assert "dance" in ev["detail"]["reason"]
        assert stack.state("motion")["mode"] == "imitation"
    finally:
        sub.undeclare()


def test_malformed_zenoh_payloads_are_counted_and_the_process_keeps_running(stack):
    before = stack.state("motion")["rejected_messages"]
    for key, payload in [(stack.keys.motion_mode, b"\xff\xfe\x00"), (stack.keys.motion_mode, b"x" * 5000),
                         (stack.keys.motion_estop, b"maybe"), (stack.keys.motion_estop, b"")]:
        stack.session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
    wait_for(lambda: stack.state("motion")["rejected_messages"] - before >= 4, 20, "4 rejected payloads counted")
    state = stack.state("motion")
    assert state["estop"] is False and stack.procs["motion"].proc.poll() is None


def test_estop_latches_across_processes_until_released(stack):
    stack.session.put(stack.keys.motion_estop, "engage", congestion_control=zenoh.CongestionControl.BLOCK)
    wait_for(lambda: stack.state("sim")["estop"], 20, "the sim's servos to latch the e-stop")
    t0 = time.monotonic()
    wait_for(lambda: any(isinstance(f, proto.JointStateFrame) and f.estop_latched for _, f in stack.monitor.decoded(t0)),
             10, "JointState frames flagging the latch")
    latched_at = time.monotonic()
    time.sleep(0.3)  # a window in which no command may get through
    cmds = [f for t, f in stack.monitor.decoded(latched_at) if isinstance(f, proto.JointCommandFrame)]
    assert cmds == [], "the motion process kept streaming commands under e-stop"
    assert stack.state("sim")["estop"]  # still latched: nothing released it
    stack.session.put(stack.keys.motion_estop, "release", congestion_control=zenoh.CongestionControl.BLOCK)
    wait_for(lambda: not stack.state("sim")["estop"], 20, "the release")
    t1 = time.monotonic()
    wait_for(lambda: any(isinstance(f, proto.JointCommandFrame) for _, f in stack.monitor.decoded(t1)), 10, "commands again")


def test_losing_sensing_falls_back_to_search(stack):
    zenoh_cli(stack, "put", "-k", stack.keys.motion_mode, "-v", "imitation")
    wait_for(lambda: stack.state("motion")["behaviour"] == "imitation", 20, "behaviour imitation")
    token = stack.session.liveliness().declare_token(stack.keys.alive("sensing"))
    wait_for(lambda: "sensing" in stack.state("motion")["peers"], 20, "motion to see sensing")
    token.undeclare()
    state = wait_for(lambda: (s := stack.state("motion")) and "sensing" not in s["peers"] and s, 20, "sensing gone")
    assert state["behaviour"] == "search" and state["mode"] == "imitation"


def hubot_cli(stack, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hubot.cli", *args, "--connect", f"tcp/127.0.0.1:{stack.zenoh_port}"],
                          capture_output=True, text=True, timeout=60)


def test_hubot_cli_sets_and_reads_the_mode_and_reports_status(stack):
    out = hubot_cli(stack, "mode", "set", "interaction")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "mode=interaction behaviour=interaction estop=false"
    assert stack.state("motion")["mode"] == "interaction"
    assert hubot_cli(stack, "mode", "get").stdout.startswith("mode=interaction")
    bad = hubot_cli(stack, "mode", "set", "dance")
    assert bad.returncode == 2 and "'dance' is not one of" in bad.stderr and "Traceback" not in bad.stderr
    status = hubot_cli(stack, "status")
    assert "motion   alive" in status.stdout and "sim      alive" in status.stdout
    assert "sensing  DOWN" in status.stdout and status.returncode == 1  # this stack runs no sensing process
    assert f"servos {len(JOINTS)}/{len(JOINTS)} alive" in status.stdout
    engaged = hubot_cli(stack, "estop", "engage")
    assert engaged.returncode == 0 and engaged.stdout.strip() == "estop=true", engaged.stderr
    wait_for(lambda: stack.state("sim")["estop"], 20, "the servos to latch")
    released = hubot_cli(stack, "estop", "release")
    assert released.returncode == 0 and released.stdout.strip() == "estop=false", released.stderr
    wait_for(lambda: not stack.state("sim")["estop"], 20, "the servos to release")


def test_hubot_cli_without_a_robot_says_so():
    out = subprocess.run([sys.executable, "-m", "hubot.cli", "mode", "get", "--connect", f"tcp/127.0.0.1:{free_port()}"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "hubot-motion is not reachable" in out.stderr
