"""Zenoh with the shipped access control on loopback: who may put what, who may join at all, config errors."""
from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import zenoh

from common.errors import BusError, ConfigError
from common.zenoh_session import get_one, open_session
from helpers import free_port, wait_for
from zenoh_creds import make_creds, zenoh_cfg

ZENOH_CLI = Path(sys.executable).with_name("zenoh")
REPO_DEPLOY = Path(__file__).resolve().parents[2] / "deploy" / "zenoh"


class Hub:
    """The listening side as hubot-motion opens it, recording every sample that reaches it."""

    def __init__(self, creds: Path, entry: str) -> None:
        self.session = open_session(zenoh_cfg(creds, "motion", entry), role="listen")
        self.got: list[tuple[str, str]] = []
        self._lock = threading.Lock()
        self.sub = self.session.declare_subscriber("hubot/**", self._on)
        self.q = self.session.declare_queryable("hubot/motion/state", lambda q: q.reply(q.key_expr, "state"))

    def _on(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.got.append((str(sample.key_expr), sample.payload.to_bytes().decode()))

    def has(self, key: str, value: str) -> bool:
        with self._lock:
            return (key, value) in self.got


def barrier(session: zenoh.Session) -> None:
    """A query answered by the hub: everything this session put before has been handled there (one ordered link)."""
    assert get_one(session, "hubot/motion/state", timeout_s=5.0) == b"state"


@pytest.fixture(scope="module")
def net(tmp_path_factory):
    creds = make_creds(tmp_path_factory.mktemp("creds"), "127.0.0.1")
    entry = f"tls/127.0.0.1:{free_port()}"
    hub = Hub(creds, entry)
    clients = {u: open_session(zenoh_cfg(creds, u, entry), connect_timeout_s=10) for u in
               ("operator", "viewer", "sensing", "sim")}
    yield hub, clients, creds, entry
    for s in clients.values():
        s.close()
    hub.session.close()


@pytest.mark.parametrize("user,key,allowed", [
    ("operator", "hubot/motion/mode", True),
    ("operator", "hubot/motion/estop", True),
    ("viewer", "hubot/motion/mode", False),
    ("viewer", "hubot/motion/estop", False),
    ("sensing", "hubot/motion/estop", False),
    ("sim", "hubot/motion/mode", False),
    ("sensing", "hubot/sensing/hand", True),
    ("viewer", "hubot/sensing/hand", False),
    ("sim", "hubot/sensing/hand", False),
    ("operator", "hubot/sensing/hand", False),
    ("sim", "hubot/sim/truth", True),
    ("sensing", "hubot/sim/camera", False),
    ("viewer", "hubot/sim/truth", False),
    ("operator", "other/key", False),
])
def test_only_the_right_identity_may_put(net, user, key, allowed):
    hub, clients, _, _ = net
    value = f"{user}-{key}"
    clients[user].put(key, value)
    barrier(clients[user])
    if allowed:
        wait_for(lambda: hub.has(key, value), 5, f"{user}'s put on {key}")
    assert hub.has(key, value) == allowed


def test_a_viewer_reads_what_the_others_publish_and_queries_state(net):
    hub, clients, _, _ = net
    seen = []
    sub = clients["viewer"].declare_subscriber("hubot/sensing/**", lambda s: seen.append(s.payload.to_bytes()))
    try:
        barrier(clients["viewer"])
        wait_for(lambda: (clients["sensing"].put("hubot/sensing/human", b"h"), seen)[1], 10, "the viewer to get sensing's data")
        assert get_one(clients["viewer"], "hubot/motion/state") == b"state"
    finally:
        sub.undeclare()


def test_a_queryable_of_sensing_answers_the_operator_but_a_viewer_cannot_declare_one(net):
    hub, clients, _, _ = net
    ok = clients["sensing"].declare_queryable("hubot/sensing/state", lambda q: q.reply(q.key_expr, "sensing-state"))
    fake = clients["viewer"].declare_queryable("hubot/motion/fake", lambda q: q.reply(q.key_expr, "forged"))
    try:
        barrier(clients["sensing"])
        barrier(clients["viewer"])
        wait_for(lambda: get_one(clients["operator"], "hubot/sensing/state", 1.0) == b"sensing-state", 10,
                 "sensing's queryable through the hub")
        assert get_one(clients["operator"], "hubot/motion/fake", 1.0) is None
    finally:
        ok.undeclare()
        fake.undeclare()


def test_only_a_process_may_announce_itself_alive(net):
    hub, clients, _, _ = net
    forged = clients["viewer"].liveliness().declare_token("hubot/alive/sensing-forged")
    real = clients["sim"].liveliness().declare_token("hubot/alive/sim")
    try:
        barrier(clients["viewer"])
        alive = lambda: {str(r.ok.key_expr) for r in hub.session.liveliness().get("hubot/alive/*", timeout=1.0) if r.ok}
        wait_for(lambda: "hubot/alive/sim" in alive(), 10, "sim's token")
        assert "hubot/alive/sensing-forged" not in alive()
    finally:
        forged.undeclare()
        real.undeclare()


@pytest.mark.parametrize("change,match", [
    ({"password_file": "{creds}/viewer.password"}, "refused login"),        # operator's name, viewer's password
    ({"password_file": "", "user": ""}, None),                              # no credentials at all
    ({"tls_ca_file": "/etc/ssl/certs/ca-certificates.crt"}, "refused login"),  # another CA
])
def test_wrong_or_missing_credentials_cannot_join(net, change, match):
    hub, _, creds, entry = net
    cfg = dataclasses.replace(zenoh_cfg(creds, "operator", entry),
                              **{k: v.replace("{creds}", str(creds)) for k, v in change.items()})
    if not Path("/etc/ssl/certs/ca-certificates.crt").exists() and "tls_ca_file" in change:
        pytest.skip("no system CA bundle here")
    if match is None:  # an unauthenticated peer opens, but never reaches anyone
        s = open_session(cfg)
        try:
            s.put("hubot/motion/mode", "unauthenticated")
            assert get_one(s, "hubot/motion/state", timeout_s=1.5) is None
        finally:
            s.close()
        assert not hub.has("hubot/motion/mode", "unauthenticated")
        return
    with pytest.raises(BusError, match=match):
        open_session(cfg, connect_timeout_s=2)


def _cfg_error(creds: Path, entry: str, user: str = "operator", role: str = "connect", **change) -> str:
    cfg = dataclasses.replace(zenoh_cfg(creds, user, entry), **change)
    with pytest.raises(ConfigError) as err:
        open_session(cfg, role=role, connect_timeout_s=1)
    return str(err.value)


def test_missing_unreadable_or_public_files_are_clear_errors(net, tmp_path):
    _, _, creds, entry = net
    assert "does not exist" in _cfg_error(creds, entry, password_file=str(tmp_path / "none"))
    public = tmp_path / "public.password"
    public.write_text("secret\n")
    public.chmod(0o644)
    assert "readable by others" in _cfg_error(creds, entry, password_file=str(public))
    empty = tmp_path / "empty.password"
    empty.write_text("\n")
    empty.chmod(0o600)
    assert "is empty" in _cfg_error(creds, entry, password_file=str(empty))
    assert "tls_ca_file" in _cfg_error(creds, entry, tls_ca_file="")
    assert "tls_ca_file" in _cfg_error(creds, entry, tls_ca_file=str(tmp_path / "none.pem"))
    no_acl = tmp_path / "no-acl.json5"
    no_acl.write_text("{ mode: 'peer' }")
    port_entry = f"tls/127.0.0.1:{free_port()}"
    assert "enabled: true" in _cfg_error(creds, port_entry, user="motion", role="listen", acl_file=str(no_acl))
    bad = tmp_path / "bad.json5"
    bad.write_text("{ access_control: ")
    assert "not a valid Zenoh JSON5" in _cfg_error(creds, port_entry, user="motion", role="listen", acl_file=str(bad))
    assert "certificate" in _cfg_error(creds, port_entry, user="motion", role="listen", tls_cert_file="", tls_key_file="")


def test_zenoh_cli_as_the_operator_puts_and_without_credentials_is_refused(net):
    if not ZENOH_CLI.exists():
        pytest.skip("zenoh-cli is not installed in this venv")
    hub, _, creds, entry = net
    base = [str(ZENOH_CLI), "--mode", "client", "--connect", entry, "--cfg", "scouting/multicast/enabled:false"]
    ok = subprocess.run(base + ["--config", str(creds / "operator.json5"), "put", "-k", "hubot/motion/mode",
                                "-v", "from-cli"], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0, ok.stderr
    wait_for(lambda: hub.has("hubot/motion/mode", "from-cli"), 10, "the operator's zenoh-cli put")
    # The same with --cfg pairs instead of a file.
    password = (creds / "operator.password").read_text().strip()
    pairs = ["--cfg", "transport/auth/usrpwd/user:operator", "--cfg", f"transport/auth/usrpwd/password:{password}",
             "--cfg", f"transport/link/tls/root_ca_certificate:{creds / 'ca.pem'}"]
    ok = subprocess.run(base + pairs + ["put", "-k", "hubot/motion/mode", "-v", "from-cfg"],
                        capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0, ok.stderr
    wait_for(lambda: hub.has("hubot/motion/mode", "from-cfg"), 10, "the --cfg put")
    refused = subprocess.run(base + ["--cfg", f"transport/link/tls/root_ca_certificate:{creds / 'ca.pem'}",
                                     "--cfg", "connect/timeout_ms:2000", "put", "-k", "hubot/motion/mode", "-v", "anon"],
                             capture_output=True, text=True, timeout=60)
    assert refused.returncode != 0  # a client without credentials gets no session at all
    viewer = subprocess.run(base + ["--config", str(creds / "viewer.json5"), "put", "-k", "hubot/motion/mode",
                                    "-v", "from-viewer"], capture_output=True, text=True, timeout=60)
    assert viewer.returncode == 0  # accepted by Zenoh, dropped by the access control: silent
    ok = subprocess.run(base + ["--config", str(creds / "operator.json5"), "put", "-k", "hubot/motion/mode",
                                "-v", "after-viewer"], capture_output=True, text=True, timeout=60)
    wait_for(lambda: hub.has("hubot/motion/mode", "after-viewer"), 10, "the operator's later put")
    assert not hub.has("hubot/motion/mode", "from-viewer") and not hub.has("hubot/motion/mode", "anon")


def test_the_default_laptop_setup_has_no_auth_and_stays_a_peer():
    from common.config import load_config
    from common.zenoh_session import zenoh_config
    cfg = load_config(environ={}).zenoh
    assert not cfg.authenticated
    conf = zenoh_config(cfg, connect=[cfg.entry])
    assert json.loads(conf.get_json("mode")) == "peer"
    assert json.loads(conf.get_json("transport/auth/usrpwd")) == {"user": None, "password": None, "dictionary_file": None}
    assert json.loads(conf.get_json("access_control"))["enabled"] is False


def test_the_shipped_robot_keys_load_and_need_a_user(tmp_path):
    from common.config import load_config
    shipped = REPO_DEPLOY / "hubot.auth.toml"
    cfg = load_config(shipped, environ={"HUBOT_ZENOH__USER": "sensing"}).zenoh
    assert cfg.authenticated and cfg.entry.startswith("tls/") and cfg.acl_file.endswith("deploy/zenoh/acl.json5")
    with pytest.raises(ConfigError, match="must name this process's user"):
        load_config(shipped, environ={})
    acl = json.loads(zenoh.Config.from_file(str(REPO_DEPLOY / "acl.json5")).get_json("access_control"))
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert {s["id"] for s in acl["subjects"]} == {"operator", "viewer", "sensing", "sim"}


@pytest.mark.parametrize("overrides,match", [
    (['zenoh.user="../etc"', 'zenoh.password_file="/x/{user}"'], "plain name"),
    (['zenoh.user="a:b"'], "plain name"),
    (['zenoh.password_file="/x"'], "must name this process's user"),
    (['zenoh.tls_cert_file="/x.pem"'], "go together"),
])
def test_auth_keys_are_checked_when_the_config_loads(overrides, match):
    from common.config import load_config
    with pytest.raises(ConfigError, match=match):
        load_config(environ={}, overrides=overrides)
