"""The deploy files name real console scripts and a config that loads."""
from __future__ import annotations

import configparser
import subprocess
import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from common.config import load_config
from helpers import REPO

UNITS = sorted((REPO / "deploy" / "systemd").glob("*.service"))


def test_every_unit_runs_an_installed_console_script_with_the_robot_config():
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert len(UNITS) >= 4
    for unit in UNITS:
        ini = configparser.ConfigParser(strict=False, interpolation=None)
        ini.read(unit)
        exec_start = ini["Service"]["ExecStart"].split()
        if unit.stem == "hubot-vcan":
            assert exec_start[0].endswith("deploy/vcan-setup.sh")
            continue
        binary = exec_start[0].rsplit("/", 1)[1]
        assert binary == unit.stem and binary in scripts, unit.name
        assert exec_start[1:] == ["--config", "/etc/hubot/hubot.toml"]
        assert ini["Service"]["KillSignal"] == "SIGTERM"


def test_robot_config_loads_and_targets_socketcan():
    cfg = load_config(REPO / "deploy" / "hubot.robot.toml", environ={})
    assert cfg.can.interface == "socketcan"


def test_shell_scripts_parse():
    for script in ("vcan-setup.sh", "install.sh"):
        subprocess.run(["bash", "-n", str(REPO / "deploy" / script)], check=True)
