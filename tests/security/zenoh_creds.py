"""Test helpers: the install step's credentials in a temporary directory, and configs that use them."""
from __future__ import annotations

import subprocess
from pathlib import Path

from common.config import load_config
from common.config.network import ZenohConfig
from helpers import REPO

ACL_FILE = REPO / "deploy" / "zenoh" / "acl.json5"


def make_creds(out: Path, *addresses: str) -> Path:
    """Run deploy/make-certs.sh into ``out`` for the given entry addresses."""
    subprocess.run(["bash", str(REPO / "deploy" / "make-certs.sh"), str(out), *addresses], check=True,
                   capture_output=True, text=True, timeout=60)
    return out


def overrides(creds: Path, user: str, entry: str) -> list[str]:
    """``--set`` overrides for a process running as ``user`` (motion listens; the others connect)."""
    out = [f'zenoh.entry="{entry}"', f'zenoh.user="{user}"', f'zenoh.password_file="{creds}/{{user}}.password"',
           f'zenoh.tls_ca_file="{creds}/ca.pem"']
    if user == "motion":
        out += [f'zenoh.users_file="{creds}/users.txt"', f'zenoh.acl_file="{ACL_FILE}"',
                f'zenoh.tls_cert_file="{creds}/motion.pem"', f'zenoh.tls_key_file="{creds}/motion.key"']
    return out


def zenoh_cfg(creds: Path, user: str, entry: str) -> ZenohConfig:
    return load_config(environ={}, overrides=overrides(creds, user, entry)).zenoh
