"""Two hosts on one machine: sensing in one network namespace, motion + sim + CAN bridge in another.

A veth pair made inside the namespaces joins them (10.203.0.1/30 - 10.203.0.2/30; nothing is
added to the machine's own namespace). Every process uses the shipped access control, user/password
and TLS (deploy/zenoh/acl.json5, deploy/make-certs.sh). Needs root and ``ip netns``.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

import pytest

from helpers import REPO, wait_for
from zenoh_creds import make_creds, overrides

pytestmark = pytest.mark.slow

ADDR_SENSING, ADDR_MOTION = "10.203.0.1", "10.203.0.2"
PORT = 7447
ENTRY = f"tls/{ADDR_MOTION}:{PORT}"
ZENOH_CLI = Path(sys.executable).with_name("zenoh")


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30, check=check)


def _why_not() -> str:
    """Why this machine cannot run the test ('' when it can)."""
    if os.geteuid() != 0:
        return "needs root (network namespaces)"
    if shutil.which("ip") is None:
        return "needs iproute2's ip"
    probe = f"hubot-probe-{os.getpid()}"
    out = _ip("netns", "add", probe, check=False)
    if out.returncode != 0:
        return f"cannot create a network namespace here: {out.stderr.strip()}"
    _ip("netns", "del", probe, check=False)
    return ""


class NsProc:
    """A process of this project inside a namespace, its output read line by line (events and states apart)."""

    def __init__(self, ns: str, name: str, args: list[str]) -> None:
        self.name = name
        self.lines: deque[str] = deque(maxlen=300)
        self.events: list[dict] = []
        self.state: dict | None = None
        self._lock = threading.Lock()
        env = dict(os.environ, PYTHONUNBUFFERED="1", PYTHONPATH=f"{REPO}:{REPO / 'tests' / 'security'}:{REPO / 'tests'}")
        env = {k: v for k, v in env.items() if not k.startswith("HUBOT_")}
        self.proc = subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, *args], cwd=REPO, env=env, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            line = line.rstrip()
            kind, _, rest = line.partition(" ")
            with self._lock:
                try:
                    if kind == "STATE":
                        self.state = json.loads(rest)
                    elif kind == "EVENT":
                        self.events.append(json.loads(rest) | {"seen_s": time.monotonic()})
                    else:
                        self.lines.append(line)
                except json.JSONDecodeError as err:  # kept for the failure report; the reader goes on
                    self.lines.append(f"undecodable {kind} line ({err}): {line}")

    def wait_line(self, needle: str, timeout_s: float) -> None:
        def found():
            if self.proc.poll() is not None:
                raise AssertionError(f"{self.name} exited ({self.proc.returncode}):\n" + "\n".join(self.lines))
            return any(needle in l for l in list(self.lines))
        wait_for(found, timeout_s, f"{self.name} to print {needle!r}")

    def events_of(self, kind: str) -> list[dict]:
        with self._lock:
            return [e for e in self.events if e.get("type") == kind]

    def stop(self) -> int | None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        return self.proc.returncode


@pytest.fixture
def two_hosts(tmp_path):
    why = _why_not()
    if why:
        pytest.skip(why)
    tag = f"{os.getpid() % 100000}"
    ns_s, ns_m = f"hubot-s{tag}", f"hubot-m{tag}"
    veth_s, veth_m = f"hbs{tag}", f"hbm{tag}"
    procs: list[NsProc] = []
    try:
        _ip("netns", "add", ns_s)
        _ip("netns", "add", ns_m)
        # Both ends are born inside the namespaces: nothing appears in the machine's own.
        _ip("-n", ns_s, "link", "add", veth_s, "type", "veth", "peer", "name", veth_m, "netns", ns_m)
        _ip("-n", ns_s, "addr", "add", f"{ADDR_SENSING}/30", "dev", veth_s)
        _ip("-n", ns_m, "addr", "add", f"{ADDR_MOTION}/30", "dev", veth_m)
        for ns, dev in ((ns_s, veth_s), (ns_m, veth_m)):
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "link", "set", dev, "up")
        creds = make_creds(tmp_path / "creds", ADDR_MOTION)
        yield {"ns_s": ns_s, "ns_m": ns_m, "veth_s": veth_s, "creds": creds, "tmp": tmp_path, "procs": procs}
    finally:
        for p in reversed(procs):
            p.stop()
        _ip("netns", "del", ns_s, check=False)
        _ip("netns", "del", ns_m, check=False)


def _flags(creds: Path, user: str, tmp: Path) -> list[str]:
    bridge = ["--set", "can.bridge_port=54701", "--set", 'can.channel="ws://127.0.0.1:54701/"',
              "--set", f'can.bridge_token_file="{tmp / "canbus.token"}"', "--can-interface", "remote"]
    out = bridge + ["--set", f'motion.data_dir="{tmp / "data"}"']
    for item in overrides(creds, user, ENTRY):
        out += ["--set", item]
    return out


def _cli(ns: str, *args: str) -> subprocess.CompletedProcess:
    cmd = ["ip", "netns", "exec", ns, str(ZENOH_CLI), "--mode", "client", "--connect", ENTRY,
           "--cfg", "scouting/multicast/enabled:false", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60)


def test_the_loop_across_two_hosts_with_access_control(two_hosts):
    h = two_hosts
    creds, tmp, procs = h["creds"], h["tmp"], h["procs"]

    def start(ns: str, name: str, args: list[str], ready: str, timeout_s: float = 90) -> NsProc:
        p = NsProc(ns, name, args)
        procs.append(p)
        p.wait_line(ready, timeout_s)
        return p

    start(h["ns_m"], "canbus", ["-m", "common.can.bridge", *_flags(creds, "motion", tmp)], "serving")
    start(h["ns_m"], "motion", ["-m", "motion_cpu.main", *_flags(creds, "motion", tmp)], "hubot-motion: up")
    start(h["ns_m"], "sim", ["-m", "sim.main", *_flags(creds, "sim", tmp)], "hubot-sim: up")
    start(h["ns_s"], "sensing", ["-m", "sensing_cpu.main", *_flags(creds, "sensing", tmp)], "hubot-sensing: up")
    probe = start(h["ns_m"], "probe", [str(REPO / "tests" / "security" / "ns_probe.py"),
                                       *overrides(creds, "viewer", ENTRY)], "PROBE up", 60)

    # The loop works across the link: sensing's hand samples pass motion (the hub) to a reader.
    state = wait_for(lambda: (s := probe.state) and {"sensing", "sim"} <= set(s["peers"]) and s["hand_samples"] > 5
                     and s, 120, "motion to see sensing and sim, and hand samples to arrive across the link")
    assert state["servos_alive"] == state["servos_total"]
    mode_before = state["mode"]
    assert mode_before != "imitation"

    if ZENOH_CLI.exists():
        ca = ["--cfg", f"transport/link/tls/root_ca_certificate:{creds / 'ca.pem'}"]
        # Without credentials: no session at all (the connect fails), from the other host.
        anon = _cli(h["ns_s"], *ca, "--cfg", "connect/timeout_ms:3000", "put", "-k", "hubot/motion/mode", "-v", "interaction")
        assert anon.returncode != 0
        # A peer without credentials "succeeds" (exit 0) but reaches nobody.
        peer = subprocess.run(["ip", "netns", "exec", h["ns_s"], str(ZENOH_CLI), "--mode", "peer", "--connect", ENTRY,
                               "--cfg", "scouting/multicast/enabled:false", *ca, "put", "-k", "hubot/motion/mode",
                               "-v", "interaction"], capture_output=True, text=True, timeout=60)
        assert peer.returncode == 0, peer.stderr
        # The viewer is authenticated, but may only read: the put is dropped silently.
        viewer = _cli(h["ns_s"], "--config", str(creds / "viewer.json5"), "put", "-k", "hubot/motion/mode",
                      "-v", "interaction")
        assert viewer.returncode == 0, viewer.stderr
        operator = _cli(h["ns_s"], "--config", str(creds / "operator.json5"), "put", "-k", "hubot/motion/mode",
                        "-v", "imitation")
        assert operator.returncode == 0, operator.stderr
        state = wait_for(lambda: (s := probe.state) and s["mode"] == "imitation" and s, 30, "the operator's mode")
        # Nothing put before the operator's took effect (it would have arrived first, on the same route).
        assert [e["detail"].get("mode") for e in probe.events_of("mode_changed")] == ["imitation"]
        wait_for(lambda: probe.state["behaviour"] == "imitation", 30, "imitation to run")

    # Cut the link: motion loses sensing when the lease expires and falls back to a safe behaviour.
    lost_before = len([e for e in probe.events_of("peer_lost") if e["detail"].get("process") == "sensing"])
    cut_s = time.monotonic()
    _ip("-n", h["ns_s"], "link", "set", h["veth_s"], "down")
    lost = wait_for(lambda: [e for e in probe.events_of("peer_lost") if e["detail"].get("process") == "sensing"]
                    [lost_before:], 15, "motion's peer_lost event for sensing")
    print(f"\npeer_lost seen {lost[0]['seen_s'] - cut_s:.2f} s after the link went down (lease 1 s)")
    state = wait_for(lambda: (s := probe.state) and "sensing" not in s["peers"] and s, 10, "sensing out of the peers")
    assert state["behaviour"] == "search" and state["mode"] in ("imitation", mode_before)
    assert "sim" in state["peers"]  # the host's own processes are untouched

    # Restore: sensing reconnects by itself and the hand samples flow again.
    hands = probe.state["hand_samples"]
    up_s = time.monotonic()
    _ip("-n", h["ns_s"], "link", "set", h["veth_s"], "up")
    wait_for(lambda: (s := probe.state) and "sensing" in s["peers"] and s["hand_samples"] > hands + 5, 60,
             "sensing back and hand samples flowing again")
    print(f"sensing back {time.monotonic() - up_s:.2f} s after the link came up")
    if ZENOH_CLI.exists():
        wait_for(lambda: probe.state["behaviour"] == "imitation", 30, "imitation to resume")

    # `hubot` as the viewer cannot engage the e-stop (it says why); as the operator it can, from the other host.
    refused = _hubot(h["ns_s"], creds, "viewer", "estop", "engage")
    assert refused.returncode != 0 and "allowed to put" in refused.stderr, refused.stderr
    assert probe.state["estop"] is False
    engaged = _hubot(h["ns_s"], creds, "operator", "estop", "engage")
    assert engaged.returncode == 0 and "estop=true" in engaged.stdout, engaged.stdout + engaged.stderr
    wait_for(lambda: probe.state["estop"] is True, 10, "the e-stop in the state")
    released = _hubot(h["ns_s"], creds, "operator", "estop", "release")
    assert released.returncode == 0 and "estop=false" in released.stdout, released.stdout + released.stderr
    assert all(p.proc.poll() is None for p in procs), "a process died: " + ", ".join(p.name for p in procs)


def _hubot(ns: str, creds: Path, user: str, *args: str) -> subprocess.CompletedProcess:
    """The operator client as ``user``, in namespace ``ns``."""
    sets = [x for item in overrides(creds, user, ENTRY) for x in ("--set", item)]
    return subprocess.run(["ip", "netns", "exec", ns, sys.executable, "-m", "hubot.cli", *args, *sets], cwd=REPO,
                          capture_output=True, text=True, timeout=60,
                          env={k: v for k, v in os.environ.items() if not k.startswith("HUBOT_")})
