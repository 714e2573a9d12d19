"""The layered config: defaults -> file -> environment -> command line, and one clear line per bad value."""
from __future__ import annotations

import ipaddress
import subprocess
import sys

import pytest

from common.config import load_config, to_toml
from common.errors import ConfigError

#: The unspecified ("all interfaces") addresses, which the config must refuse to bind.
ANY_V4, ANY_V6 = str(ipaddress.IPv4Address(0)), str(ipaddress.IPv6Address(0))


def test_layers_apply_in_order(tmp_path):
    f = tmp_path / "hubot.toml"
    f.write_text('[can]\ninterface = "virtual"\nbridge_port = 54702\n[sim]\ncamera_rate_hz = 15\n')
    cfg = load_config(f, environ={"HUBOT_CAN__BRIDGE_PORT": "54703", "HUBOT_SIM__CAMERA_WIDTH": "320"},
                      overrides=["can.bridge_port=54704"])
    assert cfg.can.interface == "virtual"          # from the file
    assert cfg.sim.camera_width == 320             # from the environment
    assert cfg.can.bridge_port == 54704            # the command line wins over both
    assert cfg.sim.camera_rate_hz == 15.0 and isinstance(cfg.sim.camera_rate_hz, float)


def test_environment_names_the_file(tmp_path):
    f = tmp_path / "x.toml"
    f.write_text('[zenoh]\nprefix = "lab/hubot2"\n')
    assert load_config(environ={"HUBOT_CONFIG": str(f)}).zenoh.prefix == "lab/hubot2"


@pytest.mark.parametrize("override, words", [
    ("can.interface=carrier_pigeon", ["[can]", "interface", "carrier_pigeon", "socketcan"]),
    ("sim.camera_width=-1", ["[sim]", "camera_width", "-1", ">="]),
    ("ssga1.population=ten", ["[ssga1]", "population", "ten", "integer"]),
    (f"zenoh.entry=tcp/{ANY_V4}:7447", ["[zenoh]", "entry", "wildcard"]),
    (f"zenoh.entry=tcp/[{ANY_V6}]:7447", ["[zenoh]", "entry", "wildcard"]),
    (f"can.bridge_host={ANY_V4}", ["[can]", "bridge_host", "wildcard"]),
    ("motion.mode=dance", ["[motion]", "mode", "dance", "imitation"]),
    ("nosuch.key=1", ["unknown section", "nosuch"]),
    ("can.nosuch=1", ["unknown key", "nosuch", "bridge_port"]),
    ("can.bitrate=1000000", ["can.bitrate was removed", "deploy/networkd/80-hubot-can0.network"]),
    ("can.interface", ["section.key=value"]),
    ("demo.video_width=300", ["[demo]", "video_width", "300", "multiple of 16"]),
    ("demo.quick_gestures=[]", ["[demo]", "quick_gestures", "gesture names"]),
])
def test_bad_values_give_one_clear_line(override, words):
    with pytest.raises(ConfigError) as info:
        load_config(overrides=[override], environ={})
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


def test_an_old_file_that_sets_a_removed_key_is_refused_with_why(tmp_path):
    old = tmp_path / "old.toml"
    old.write_text('[can]\ninterface = "virtual"\nbitrate = 1000000\n')
    with pytest.raises(ConfigError) as info:
        load_config(old, environ={})
    msg = str(info.value)
    assert "\n" not in msg and "can.bitrate was removed" in msg and str(old) in msg


def test_bad_files_are_named(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "missing.toml", environ={})
    bad = tmp_path / "bad.toml"
    bad.write_text("[can\ninterface=")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad, environ={})
    wrong = tmp_path / "wrong.toml"
    wrong.write_text("can = 3\n")
    with pytest.raises(ConfigError, match="must be a table"):
        load_config(wrong, environ={})


def test_rendered_config_reads_back_identically(tmp_path):
    cfg = load_config(overrides=["can.interface=virtual", "sim.seed=7"], environ={})
    f = tmp_path / "round.toml"
    f.write_text(to_toml(cfg))
    assert load_config(f, environ={}) == cfg


def test_shipped_reference_is_the_defaults():
    """config/hubot.toml documents every tunable; it must say exactly what the code defaults to."""
    from helpers import REPO
    shipped = (REPO / "config" / "hubot.toml").read_text()
    header, _, body = shipped.partition("\n\n")
    assert body == to_toml(load_config(environ={}), comments=True), (
        "config/hubot.toml is stale: regenerate it with `hubot config show --comments` (keep the header)")


def test_cli_rejects_a_bad_flag_with_one_line():
    out = subprocess.run([sys.executable, "-m", "hubot.cli", "config", "check", "--set", "can.bridge_port=0"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "error: config [can] bridge_port = 0" in out.stderr
    assert "Traceback" not in out.stderr


#: Every spelling of "all interfaces" a resolver or Zenoh accepts; each must be refused.
WILDCARD_ENTRIES = [
    "tcp/0:7447", "tcp/0.0.0.0:7447", "tcp/0.0.0.0", "tcp/[::]:7447", "tcp/:::7447", "tcp/[::ffff:0.0.0.0]:7447",
    "tcp/[0:0:0:0:0:0:0:0]", "tcp/[0:0:0:0:0:0:0:0]:7447", "tcp/0x0:7447", "tcp/0.0:7447", "tcp/00:7447",
    "tcp/:7447", "tcp/[]:7447", "udp/0.0.0.0:7447", "tls/[::]:7447", "tcp/0.0.0.0:7447#iface=eth0",
    "tcp/[::%eth0]:7447",
]
WILDCARD_HOSTS = ["0", "0.0.0.0", "::", "[::]", "", " ", "::ffff:0.0.0.0", "0x0", "0:0:0:0:0:0:0:0"]


@pytest.mark.parametrize("entry", WILDCARD_ENTRIES)
def test_hubot_config_check_rejects_every_wildcard_entry(entry, capsys):
    from hubot.cli import main as hubot_main
    for key in ("zenoh.entry", "zenoh.listen"):
        value = f'"{entry}"' if key == "zenoh.entry" else f'["tcp/127.0.0.1:7448", "{entry}"]'
        with pytest.raises(SystemExit) as info:
            hubot_main(["config", "check", "--set", f"{key}={value}"])
        err = capsys.readouterr().err
        assert info.value.code == 2 and err.count("\n") == 1, err
        assert "wildcard" in err and entry in err and "[zenoh]" in err, err


@pytest.mark.parametrize("host", WILDCARD_HOSTS)
def test_hubot_config_check_rejects_every_wildcard_bridge_host(host, capsys):
    from hubot.cli import main as hubot_main
    with pytest.raises(SystemExit) as info:
        hubot_main(["config", "check", "--set", f'can.bridge_host="{host}"'])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1, err
    assert "[can] bridge_host" in err and "wildcard" in err, err


@pytest.mark.parametrize("entry", ["tcp/127.0.0.1:7447", "tcp/[::1]:7447", "tcp/10.0.0.2:7447", "tcp/localhost:7447",
                                   "tls/10.0.0.2:7447", "tcp/127.0.0.1:7447#iface=lo", "unixsock-stream//run/hubot.sock"])
def test_concrete_entries_are_accepted(entry):
    assert load_config(overrides=[f'zenoh.entry="{entry}"'], environ={}).zenoh.entry == entry


@pytest.mark.parametrize("entry", ["tcp/127.0.0.1", "tcp/127.0.0.1:http", "tcp/127.0.0.1:70000", "carrier/1.2.3.4:1",
                                   "tcp/[::1:7447"])
def test_malformed_entries_give_one_line(entry):
    with pytest.raises(ConfigError) as info:
        load_config(overrides=[f'zenoh.entry="{entry}"'], environ={})
    assert "\n" not in str(info.value) and "must look like" in str(info.value)
