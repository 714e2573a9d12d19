"""The CAN bridge edge: loopback only, no files, WebSocket clients need the token and no foreign Origin."""
from __future__ import annotations

import base64
import os
import socket
import stat
import subprocess
import sys
import threading
import time

import can
import pytest

from common.can.bridge import REQUEST_DEADLINE_S, Bridge
from common.can.bus import open_bus
from common.can.remote import ensure_token, read_token
from common.config import load_config
from common.errors import BusError
from helpers import REPO, free_port, wait_for


@pytest.fixture
def bridge(tmp_path):
    port = free_port()
    cfg = load_config(environ={}, overrides=[
        f"can.bridge_port={port}", 'can.bridge_channel="security-test"', f'can.channel="ws://127.0.0.1:{port}/"',
        f'can.bridge_token_file="{tmp_path / "state" / "canbus.token"}"',
        'can.bridge_allowed_origins=["http://127.0.0.1:8080"]']).can
    b = Bridge(cfg)
    yield b, cfg
    b.close()


def _raw(port: int, request: bytes) -> bytes:
    """Send ``request`` as it is (no path normalisation, unlike an HTTP library) and read the whole answer."""
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        s.sendall(request)
        out = b""
        while chunk := s.recv(65536):
            out += chunk
    return out


def _upgrade(port: int, *, token: str | None = None, origin: str | None = None) -> bytes:
    """A hand-made WebSocket upgrade request; returns the status line."""
    key = base64.b64encode(os.urandom(16)).decode()
    lines = [f"GET / HTTP/1.1", f"Host: 127.0.0.1:{port}", "Upgrade: websocket", "Connection: Upgrade",
             f"Sec-WebSocket-Key: {key}", "Sec-WebSocket-Version: 13", "Sec-WebSocket-Protocol: can.json.v1"]
    if token is not None:
        lines.append(f"Authorization: Bearer {token}")
    if origin is not None:
        lines.append(f"Origin: {origin}")
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        return s.recv(4096).split(b"\r\n", 1)[0]


def test_a_client_that_drips_its_request_is_dropped_at_the_deadline(bridge):
    # One header line every 1.5 s never lets the socket's per-read timeout fire; the deadline for the
    # whole request does. Many such clients would otherwise hold a thread each, for ever.
    b, cfg = bridge
    clients = [socket.create_connection(("127.0.0.1", cfg.bridge_port), timeout=5) for _ in range(10)]
    try:
        for s in clients:
            s.sendall(b"GET / HTTP/1.1\r\n")
        closed: set[int] = set()
        deadline_s = REQUEST_DEADLINE_S * 3
        ends = threading.Event()
        start = time.monotonic()
        while len(closed) < len(clients) and time.monotonic() - start < deadline_s:
            for i, s in enumerate(clients):
                if i in closed:
                    continue
                try:
                    s.sendall(b"X-Drip: 1\r\n")
                    s.setblocking(False)
                    try:
                        if s.recv(4096) == b"":
                            closed.add(i)
                    except BlockingIOError:
                        pass
                    finally:
                        s.setblocking(True)
                except OSError:  # reset by the bridge
                    closed.add(i)
            ends.wait(1.5)
        assert len(closed) == len(clients), f"{len(clients) - len(closed)} dripping clients still open after {deadline_s} s"
    finally:
        for s in clients:
            s.close()


def test_the_token_file_is_made_private_and_kept(bridge):
    b, cfg = bridge
    path = os.path.expanduser(cfg.bridge_token_file)
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    assert stat.S_IMODE(os.stat(os.path.dirname(path)).st_mode) == 0o700
    token = read_token(cfg.bridge_token_file)
    assert len(token) == 64 and ensure_token(cfg.bridge_token_file) == token  # a second start keeps it


def test_a_public_token_file_is_refused_with_a_clear_error(tmp_path):
    path = tmp_path / "t"
    path.write_text("x" * 64)
    path.chmod(0o644)
    with pytest.raises(BusError, match="readable by others"):
        ensure_token(str(path))
    cfg = load_config(environ={}, overrides=[f'can.bridge_token_file="{path}"']).can
    with pytest.raises(BusError, match="readable by others"):
        open_bus(cfg)


@pytest.mark.parametrize("path", ["/../../../../etc/passwd", "/index.html", "/", "/%2e%2e/%2e%2e/etc/passwd"])
def test_plain_http_gets_no_file(bridge, path):
    b, _ = bridge
    port = b.server.server_port
    answer = _raw(port, f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n".encode())
    head, _, body = answer.partition(b"\r\n\r\n")
    assert head.startswith(b"HTTP/1.1 404"), head
    assert body == b"" and b"root:" not in answer


def test_curl_path_traversal_gets_no_file(bridge):
    b, _ = bridge
    out = subprocess.run(["curl", "-s", "--path-as-is", "-w", "\n%{http_code}",
                          f"http://127.0.0.1:{b.server.server_port}/../../../../etc/passwd"],
                         capture_output=True, text=True, timeout=30)
    if out.returncode == 127:
        pytest.skip("curl is not installed")
    assert out.stdout.strip() == "404" and "root:" not in out.stdout


def test_other_methods_get_nothing(bridge):
    b, _ = bridge
    answer = _raw(b.server.server_port, b"HEAD /../../etc/passwd HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
    assert answer.startswith(b"HTTP/1.1 501") and b"root:" not in answer


def test_websocket_without_or_with_a_wrong_token_is_refused(bridge):
    b, cfg = bridge
    port = b.server.server_port
    token = read_token(cfg.bridge_token_file)
    assert _upgrade(port).startswith(b"HTTP/1.1 403")
    assert _upgrade(port, token="0" * 64).startswith(b"HTTP/1.1 403")
    assert _upgrade(port, token=token[:-1]).startswith(b"HTTP/1.1 403")
    assert _upgrade(port, token=token).startswith(b"HTTP/1.1 101")  # the same request with the token passes
    wait_for(lambda: b.server.refused >= 3, 5, "the refusals to be counted")


def test_a_foreign_origin_is_refused_even_with_the_token(bridge):
    b, cfg = bridge
    port = b.server.server_port
    token = read_token(cfg.bridge_token_file)
    assert _upgrade(port, token=token, origin="http://evil.example").startswith(b"HTTP/1.1 403")
    assert _upgrade(port, token=token, origin="null").startswith(b"HTTP/1.1 403")
    assert _upgrade(port, token=token, origin="http://127.0.0.1:8080").startswith(b"HTTP/1.1 101")


def test_the_library_client_without_a_token_cannot_join(bridge):
    b, _ = bridge
    with pytest.raises((AssertionError, can.CanError, OSError)):
        can.Bus(interface="remote", channel=f"ws://127.0.0.1:{b.server.server_port}/")


def test_the_real_client_with_the_token_carries_frames_both_ways(bridge):
    _, cfg = bridge
    a, c = open_bus(cfg), open_bus(cfg)
    try:
        a.send(can.Message(arbitration_id=0x101, data=b"\x01\x02", is_extended_id=False))
        got = wait_for(lambda: c.recv(0.2), 10, "the frame through the bridge")
        assert got.arbitration_id == 0x101 and bytes(got.data) == b"\x01\x02"
    finally:
        a.shutdown()
        c.shutdown()


def test_a_client_with_another_token_gets_a_clear_error(bridge, tmp_path):
    _, cfg = bridge
    other = tmp_path / "other.token"
    other.write_text("f" * 64)
    other.chmod(0o600)
    bad = load_config(environ={}, overrides=[f'can.channel="{cfg.channel}"', f'can.bridge_token_file="{other}"']).can
    with pytest.raises(BusError, match="refused this client"):
        open_bus(bad)


def test_periodic_sends_are_not_served(bridge):
    """A periodic task in the server would keep commanding the servos after its client died."""
    _, cfg = bridge
    a, c = open_bus(cfg), open_bus(cfg)
    try:
        task = a.send_periodic(can.Message(arbitration_id=0x102, data=b"\x07", is_extended_id=False), 0.01)
        with pytest.raises(can.CanError, match="not served"):
            wait_for(lambda: a.recv(0.2) and False, 5, "the bridge's refusal")
        task.stop()
        assert c.recv(0.3) is None  # nothing was sent on the server's side
    finally:
        a.shutdown()
        c.shutdown()


@pytest.mark.parametrize("host", ["10.1.2.3", "192.168.0.1", "localhost", "example.org"])
def test_the_bridge_refuses_any_address_but_loopback(tmp_path, host):
    out = subprocess.run([sys.executable, "-m", "common.can.bridge", "--set", f'can.bridge_host="{host}"',
                          "--set", f"can.bridge_port={free_port()}",
                          "--set", f'can.bridge_token_file="{tmp_path / "t"}"'],
                         capture_output=True, text=True, timeout=60, cwd=REPO)
    assert out.returncode == 2, out.stderr
    assert "loopback address only" in out.stderr and "Traceback" not in out.stderr
