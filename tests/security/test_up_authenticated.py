"""``hubot up`` with the shipped user/password, access control and TLS on one machine.

The person runs ``hubot up`` as the operator; each child must sign in as itself (motion, sim,
sensing), or the access control refuses its liveliness token and its publications.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from collections import deque

import pytest

from helpers import REPO, free_port, wait_for
from zenoh_creds import ACL_FILE, make_creds, overrides

pytestmark = pytest.mark.slow


class Up:
    """``hubot up`` as a subprocess, its output kept line by line."""

    def __init__(self, flags: list[str]) -> None:
        env = {k: v for k, v in os.environ.items() if not k.startswith("HUBOT_")} | {"PYTHONUNBUFFERED": "1"}
        self.lines: deque[str] = deque(maxlen=400)
        self.proc = subprocess.Popen([sys.executable, "-m", "hubot.cli", "up", *flags], cwd=REPO, env=env, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        threading.Thread(target=lambda: [self.lines.append(l.rstrip()) for l in self.proc.stdout], daemon=True).start()

    def said(self, text: str) -> bool:
        if self.proc.poll() is not None and not any(text in l for l in list(self.lines)):
            raise AssertionError(f"hubot up exited ({self.proc.returncode}):\n" + "\n".join(self.lines))
        return any(text in l for l in list(self.lines))

    def stop(self) -> int | None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        return self.proc.returncode


def _sets(items: list[str]) -> list[str]:
    return [x for item in items for x in ("--set", item)]


def _hubot(creds, user: str, entry: str, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("HUBOT_")}
    return subprocess.run([sys.executable, "-m", "hubot.cli", *args, *_sets(overrides(creds, user, entry))], cwd=REPO,
                          env=env, capture_output=True, text=True, timeout=60)


def test_hubot_up_runs_each_child_as_its_own_user(tmp_path):
    creds = make_creds(tmp_path / "creds", "127.0.0.1")
    entry = f"tls/127.0.0.1:{free_port()}"
    port = free_port()
    # The robot's auth keys, as deploy/zenoh/hubot.auth.toml gives them, with the person as the operator.
    auth = overrides(creds, "operator", entry) + [
        f'zenoh.users_file="{creds}/users.txt"', f'zenoh.acl_file="{ACL_FILE}"',
        f'zenoh.tls_cert_file="{creds}/motion.pem"', f'zenoh.tls_key_file="{creds}/motion.key"']
    flags = _sets(auth + [f"can.bridge_port={port}", f'can.channel="ws://127.0.0.1:{port}/"',
                          f'can.bridge_token_file="{tmp_path / "canbus.token"}"',
                          f'motion.data_dir="{tmp_path / "data"}"']) + ["--can-interface", "remote", "--no-camera"]
    up = Up(flags)
    try:
        wait_for(lambda: up.said("hubot up: all up"), 120, "hubot up to start every child and see them alive")
        # The operator changes the mode; a viewer may not engage the e-stop.
        changed = _hubot(creds, "operator", entry, "mode", "set", "imitation")
        assert changed.returncode == 0 and "mode=imitation" in changed.stdout, changed.stdout + changed.stderr
        refused = _hubot(creds, "viewer", entry, "estop", "engage")
        assert refused.returncode != 0 and "allowed to put" in refused.stderr, refused.stderr
        state = _hubot(creds, "viewer", entry, "mode", "get")
        assert state.returncode == 0 and "estop=false" in state.stdout, state.stdout + state.stderr
        assert not any("restart" in l for l in list(up.lines)), "\n".join(up.lines)
    finally:
        code = up.stop()
    assert code == 0, "\n".join(up.lines)
    assert not any("Traceback" in l for l in up.lines), "\n".join(up.lines)
