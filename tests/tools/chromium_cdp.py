"""Headless Chromium driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``: no port).

Messages are JSON, each ended by a NUL byte; Chromium reads commands on fd 3 and writes
replies and events on fd 4.
"""
from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--remote-debugging-pipe"]


def chromium_path() -> str | None:
    for name in ("chromium", "chromium-browser", "chromium-headless-shell", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def _onto_3_and_4(read_fd: int, write_fd: int) -> None:
    """In the child: the two pipe ends become fds 3 and 4 (copied high first, so neither clobbers the other)."""
    high_r, high_w = fcntl.fcntl(read_fd, fcntl.F_DUPFD, 10), fcntl.fcntl(write_fd, fcntl.F_DUPFD, 10)
    os.dup2(high_r, 3)
    os.dup2(high_w, 4)


class Browser:
    """One headless Chromium with a fresh profile; ``evaluate`` runs JavaScript in its page."""

    def __init__(self, url: str, binary: str) -> None:
        self.profile = tempfile.mkdtemp(prefix="hubot-chromium-")
        cmd_r, self._cmd_w = os.pipe()    # we write commands, Chromium reads fd 3
        self._out_r, out_w = os.pipe()    # Chromium writes fd 4, we read
        self.proc = subprocess.Popen([binary, *FLAGS, f"--user-data-dir={self.profile}", url],
                                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                     pass_fds=(3, 4), preexec_fn=lambda: _onto_3_and_4(cmd_r, out_w))
        os.close(cmd_r)
        os.close(out_w)
        self._buf = b""
        self._id = 0
        self.session = None

    def _send(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._cmd_w, json.dumps(msg).encode() + b"\0")
        while True:
            while b"\0" not in self._buf:
                chunk = os.read(self._out_r, 1 << 16)
                if not chunk:
                    raise RuntimeError("Chromium closed the DevTools pipe")
                self._buf += chunk
            raw, self._buf = self._buf.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def attach(self, timeout_s: float = 30.0) -> None:
        """Attach to the page target Chromium opened for the URL."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            pages = [t for t in self._send("Target.getTargets")["targetInfos"] if t["type"] == "page"]
            if pages:
                self.session = self._send("Target.attachToTarget", {"targetId": pages[0]["targetId"],
                                                                    "flatten": True})["sessionId"]
                return
            time.sleep(0.2)
        raise RuntimeError("Chromium opened no page")

    def evaluate(self, expression: str):
        """The JSON value of a JavaScript expression in the page."""
        result = self._send("Runtime.evaluate", {"expression": expression, "returnByValue": True}, self.session)
        if "exceptionDetails" in result:
            raise RuntimeError(f"page script failed: {result['exceptionDetails']}")
        return result["result"].get("value")

    def close(self) -> None:
        try:
            self._send("Browser.close")
        except (RuntimeError, OSError):
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=5)
        os.close(self._cmd_w)
        os.close(self._out_r)
        shutil.rmtree(self.profile, ignore_errors=True)


def open_page(path: Path, binary: str, timeout_s: float = 30.0) -> Browser:
    """Chromium showing ``path`` (a file URL), loaded completely, images included."""
    url = path.resolve().as_uri()
    b = Browser("about:blank", binary)
    try:
        b.attach()
        b._send("Page.navigate", {"url": url}, b.session)
        end = time.monotonic() + timeout_s
        ready = f"location.href === {json.dumps(url)} && document.readyState === 'complete'"
        while not b.evaluate(ready):
            if time.monotonic() > end:
                raise RuntimeError(f"{url} did not load within {timeout_s} s")
            time.sleep(0.1)
    except BaseException:
        b.close()
        raise
    return b
