"""``hubot view`` on a real stack: a Foxglove WebSocket client gets the camera with overlays, joints and the log,
and a client that stops reading holds up neither the stack nor the other viewers.

The e-stop's latency with a stalled viewer is measured in ``bench/bench_view.py`` (figures, not asserts).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest
import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "foundation"))
from stack import Stack  # noqa: E402

from common.can import protocol as proto  # noqa: E402
from common.messages.compressed_image import read_fields  # noqa: E402
from foxglove_client import FoxgloveClient  # noqa: E402
from helpers import Proc, free_port, wait_for  # noqa: E402
from hubot.view import topics as t  # noqa: E402

pytestmark = pytest.mark.slow
WANTED = (t.CAMERA, t.ANNOTATIONS, t.JOINTS, t.LOG)


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    stack = Stack(tmp_path_factory.mktemp("view"), motion_args=["--mode", "imitation"], camera=True)
    port = free_port()
    view = Proc("view", ["-m", "hubot.cli", "view", "--connect", f"tcp/127.0.0.1:{stack.zenoh_port}",
                         "--set", f"view.port={port}"])
    try:
        view.wait_line("hubot view: serving", 60)
        warm = FoxgloveClient(f"ws://127.0.0.1:{port}")  # the stack is producing before the timed check starts
        try:
            wait_for(lambda: warm.advertised(WANTED), 10, "the channels advertised")
            warm.subscribe([t.ANNOTATIONS])
            wait_for(lambda: warm.received(t.ANNOTATIONS), 90, "sensing's first frame through the viewer")
        finally:
            warm.close()
        yield stack, view, f"ws://127.0.0.1:{port}"
    finally:
        code = view.interrupt()
        stack.close()
    assert code == 0, view.output


def _estop(stack, word: bytes) -> None:
    stack.session.put(stack.keys.motion_estop, word, priority=zenoh.Priority.REAL_TIME, express=True,
                      congestion_control=zenoh.CongestionControl.BLOCK)


def test_a_client_gets_camera_with_annotations_joints_and_a_log_line_within_2_s(live):
    stack, _, url = live
    client = FoxgloveClient(url)
    try:
        wait_for(lambda: client.advertised(WANTED), 5, "the channels advertised")
        t0 = time.monotonic()
        client.subscribe(WANTED)
        # The e-stop once raced the subscription on a loaded machine (its log line reached the viewer before
        # the subscription did, and a live viewer sends nobody the past): engage once the subscription is in
        # force, all within the same 2 s of subscribing.
        wait_for(lambda: client.received(t.CAMERA), 2.0, "the first image (the subscription in force)")
        _estop(stack, b"engage")
        wait_for(lambda: all(client.received(x) for x in (t.CAMERA, t.ANNOTATIONS, t.JOINTS))
                 and any(b"e-stop engaged" in m for m in client.received(t.LOG)), max(0.0, 2.0 - (time.monotonic() - t0)),
                 "camera, annotations, joint states and the e-stop's log line")
        elapsed = time.monotonic() - t0

        def synced() -> bool:
            """Some overlay carries the timestamp of an image received (sensing's result lags its frame)."""
            images = {bytes(read_fields(m)[1][0]) for m in client.received(t.CAMERA)}
            stamps = {bytes(read_fields(shape)[1][0]) for m in client.received(t.ANNOTATIONS)
                      for field in (1, 2, 3) for shape in read_fields(m).get(field, [])}
            return bool(images & stamps)
        wait_for(synced, 3.0, "an overlay with the timestamp of an image")
        joints = read_fields(client.received(t.JOINTS)[-1])
        assert len(joints[2]) == 12 and all(2 in read_fields(j) for j in joints[2])  # 12 joints with a position
        assert client.advertised([t.ROBOT, t.PATHS, t.COMMANDS, t.LIMITS])
        print(f"\nviewer: everything within {elapsed:.2f} s of subscribing")
    finally:
        _estop(stack, b"release")
        client.close()


def test_a_stalled_client_holds_up_neither_the_stack_nor_another_viewer(live):
    stack, view, url = live
    stalled = FoxgloveClient(url, recv_buffer=4096)
    reader = FoxgloveClient(url)
    try:
        wait_for(lambda: stalled.advertised(t.CHANNELS) and reader.advertised(WANTED), 5, "the channels")
        stalled.subscribe(list(t.CHANNELS))
        wait_for(lambda: stalled.received(t.CAMERA), 5, "the stalled client's first frames")
        stalled.stall()
        time.sleep(3.0)  # its socket buffers and the server's queue for it fill
        before = sum(len(stalled.received(x)) for x in t.CHANNELS)
        reader.subscribe([t.CAMERA, t.JOINTS])
        for _ in range(5):  # the e-stop still reaches the bus, each time
            t0 = time.monotonic()
            _estop(stack, b"engage")
            stack.monitor.wait_first(lambda _t, f: isinstance(f, proto.EStopFrame) and f.engage, t0, 5,
                                     "the EStop frame with a stalled viewer")
            _estop(stack, b"release")
            wait_for(lambda: stack.state("motion")["estop"] is False, 5, "the release")
        since = time.monotonic()
        wait_for(lambda: len(reader.received(t.CAMERA, since)) >= 5, 5, "fresh frames for the reading viewer")
        assert sum(len(stalled.received(x)) for x in t.CHANNELS) == before  # it really read nothing meanwhile
        assert view.proc.poll() is None and all(p.proc.poll() is None for p in stack.procs.values())
    finally:
        stalled.close()
        reader.close()
