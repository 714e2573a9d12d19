"""The deploy files: units that systemd accepts and sandboxes, real console scripts, a config that loads."""
from __future__ import annotations

import configparser
import ipaddress
import re
import shutil
import subprocess
import sys

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from common.can import protocol as proto
from common.config import load_config
from helpers import REPO

SYSTEMD = REPO / "deploy" / "systemd"
UNITS = sorted(SYSTEMD.glob("*.service"))
#: The goal the issue sets: `systemd-analyze security` exposure at most this for every unit.
MAX_EXPOSURE = 2.5
ANALYZE = shutil.which("systemd-analyze")
needs_analyze = pytest.mark.skipif(ANALYZE is None, reason="systemd-analyze is not installed here")


def _ini(path) -> configparser.ConfigParser:
    ini = configparser.ConfigParser(strict=False, interpolation=None, delimiters=("=",))
    ini.optionxform = str  # systemd keys are case-sensitive
    ini.read(path)
    return ini


def _staged(tmp_path):
    """The units copied with ExecStart pointing at a stub (verify checks the binary exists; it is not installed here)."""
    stub = tmp_path / "stub"
    stub.write_text("#!/bin/sh\n")
    stub.chmod(0o755)
    for unit in [*UNITS, SYSTEMD / "hubot.target"]:
        text = re.sub(r"/opt/hubot/venv/bin/[\w-]+", str(stub), unit.read_text())
        (tmp_path / unit.name).write_text(text)
    return sorted(p for p in tmp_path.iterdir() if p.suffix in (".service", ".target"))


def test_every_unit_runs_an_installed_console_script_with_the_robot_config():
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert len(UNITS) >= 4
    for unit in UNITS:
        service = _ini(unit)["Service"]
        exec_start = service["ExecStart"].split()
        binary = exec_start[0].rsplit("/", 1)[1]
        assert binary == unit.stem and binary in scripts, unit.name
        assert exec_start[1:] == ["--config", "/etc/hubot/hubot.toml"]
        assert service["KillSignal"] == "SIGTERM"


def test_every_unit_is_supervised_like_hubot_up():
    """Readiness, a watchdog, restart on failure with a start limit, part of hubot.target."""
    for unit in UNITS:
        ini = _ini(unit)
        s, u = ini["Service"], ini["Unit"]
        assert s["Type"] == "notify" and s["NotifyAccess"] == "main", unit.name
        assert float(s["WatchdogSec"]) > 0 and s["Restart"] == "on-failure", unit.name
        assert int(u["StartLimitBurst"]) >= 1 and float(u["StartLimitIntervalSec"]) > 0, unit.name
        assert u["PartOf"] == "hubot.target" and ini["Install"]["WantedBy"] == "hubot.target", unit.name
        assert s["RestartPreventExitStatus"] == "2", unit.name  # a clear error we raised: restarting cannot fix it
        families = s["RestrictAddressFamilies"].split()
        assert "AF_UNIX" in families, unit.name  # the notify socket
        if unit.stem in ("hubot-motion", "hubot-sim"):
            assert "AF_CAN" in families, unit.name
    assert _ini(SYSTEMD / "hubot.target")["Install"]["WantedBy"] == "multi-user.target"


@needs_analyze
def test_systemd_analyze_verify_is_clean(tmp_path):
    staged = _staged(tmp_path)
    out = subprocess.run([ANALYZE, "verify", *map(str, staged)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and not out.stderr.strip() and not out.stdout.strip(), out.stdout + out.stderr


@needs_analyze
@pytest.mark.parametrize("unit", [u.name for u in UNITS])
def test_systemd_analyze_security_exposure_is_low(unit, tmp_path):
    staged = {p.name: p for p in _staged(tmp_path)}
    out = subprocess.run([ANALYZE, "security", "--offline=yes", str(staged[unit])],
                         capture_output=True, text=True, timeout=120)
    match = re.search(r"Overall exposure level for \S+: (\d+\.\d+)", out.stdout + out.stderr)
    assert match, out.stdout + out.stderr
    assert float(match.group(1)) <= MAX_EXPOSURE, f"{unit}: exposure {match.group(1)}\n{out.stdout}"


def test_vcan_comes_up_at_boot_through_systemd_networkd():
    netdev = _ini(REPO / "deploy" / "networkd" / "80-hubot-vcan0.netdev")
    assert netdev["NetDev"]["Kind"] == "vcan" and netdev["NetDev"]["Name"] == "vcan0"
    network = _ini(REPO / "deploy" / "networkd" / "80-hubot-vcan0.network")
    assert network["Match"]["Name"] == "vcan0" and network["Link"]["RequiredForOnline"] == "no"
    can0 = _ini(REPO / "deploy" / "networkd" / "80-hubot-can0.network")
    assert can0["CAN"]["BitRate"] == f"{proto.BUS_BITRATE // 1_000_000}M"  # what the bus-load figures assume


def test_robot_config_loads_and_targets_socketcan():
    cfg = load_config(REPO / "deploy" / "hubot.robot.toml", environ={})
    assert cfg.can.interface == "socketcan"


def test_shell_scripts_parse():
    for script in ("vcan-setup.sh", "install.sh", "robot-config.sh", "make-certs.sh"):
        subprocess.run(["bash", "-n", str(REPO / "deploy" / script)], check=True)


@pytest.mark.parametrize("role", ["motion", "sensing", "hil", "remote"])
def test_the_install_steps_robot_config_loads_for_every_role(role, tmp_path):
    """deploy/robot-config.sh (what install.sh writes to /etc/hubot/hubot.toml): TLS and auth unless plain."""
    def written(*args: str) -> Path:
        out = subprocess.run(["bash", str(REPO / "deploy" / "robot-config.sh"), role, *args], capture_output=True,
                             text=True, timeout=30, check=True).stdout
        path = tmp_path / f"{role}-{'-'.join(args)}.toml"
        path.write_text(out)
        return path
    cfg = load_config(written("10.0.0.2"), environ={"HUBOT_ZENOH__USER": role if role != "hil" else "motion"})
    assert cfg.zenoh.entry == "tls/10.0.0.2:7447"
    assert cfg.zenoh.password_file == "/etc/hubot/zenoh/{user}.password" and cfg.zenoh.tls_ca_file
    # Only the listening CPU names the files that only it holds.
    assert bool(cfg.zenoh.users_file) == bool(cfg.zenoh.acl_file) == bool(cfg.zenoh.tls_key_file) == (role != "sensing")
    assert cfg.can.interface == ("remote" if role == "remote" else "socketcan")
    assert cfg.can.channel == {"motion": "can0", "remote": "ws://127.0.0.1:54701/"}.get(role, "vcan0")
    assert cfg.sensing.camera == ("device:0" if role == "sensing" else "sim")
    assert cfg.sensing.motion_model() == "head"  # the robot's camera rides on its head
    plain = load_config(written("127.0.0.1", "plain"), environ={})
    assert plain.zenoh.entry == "tcp/127.0.0.1:7447" and not plain.zenoh.password_file


@pytest.mark.parametrize("args, words", [(["hil", str(ipaddress.IPv4Address(0))], "wildcard"), (["hil", "::"], "wildcard"), (["dance", "10.0.0.2"], "unknown role"),
                                         (["hil", "10.0.0.2", "open"], "usage"), (["hil", "a b"], "not an address")])
def test_the_install_steps_robot_config_refuses_bad_arguments(args, words):
    out = subprocess.run(["bash", str(REPO / "deploy" / "robot-config.sh"), *args], capture_output=True, text=True,
                         timeout=30)
    assert out.returncode == 2 and words in out.stderr and not out.stdout, (out.stdout, out.stderr)
