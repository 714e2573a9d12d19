"""Shared test fixtures: free loopback ports, real subprocesses, hardware gates, leak checks."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from helpers import children_of  # noqa: E402

from common.can.bus import socketcan_available  # noqa: E402

#: Hardware gate, decided once (python-can's TEST_SOCKETCAN habit).
SOCKETCAN_OK, SOCKETCAN_WHY = socketcan_available("vcan0")


def pytest_collection_modifyitems(config, items):
    skip = pytest.mark.skip(reason=SOCKETCAN_WHY or "SocketCAN vcan0 unavailable")
    for item in items:
        if "socketcan" in item.keywords and not SOCKETCAN_OK:
            item.add_marker(skip)


@pytest.fixture(autouse=True)
def hermetic_environment(monkeypatch):
    """A user's HUBOT_* variables (config file, overrides) must not change what the tests run."""
    for name in list(os.environ):
        if name.startswith("HUBOT_"):
            monkeypatch.delenv(name)


@pytest.fixture(autouse=True)
def no_leaked_children():
    """Fail a test that leaves a child process running."""
    before = set(children_of(os.getpid()))
    yield
    leaked = set(children_of(os.getpid())) - before
    if leaked:
        for pid in leaked:
            try:
                os.kill(pid, 9)
            except ProcessLookupError:
                pass
        pytest.fail(f"test leaked child processes: {sorted(leaked)}")
