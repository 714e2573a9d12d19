"""The bridge's WebSocket: integer masking gives the library's bytes, and a batch arrives whole and in order."""
from __future__ import annotations

import os
import socket
import threading

import can
import pytest
from can_remote.websocket import BINARY, WebSocket

from common.can.bridge import Bridge
from common.can.fast_websocket import FastWebSocket, xor_mask
from common.can.remote import TokenRemoteBus, read_token
from common.config import load_config
from helpers import free_port, wait_for


@pytest.mark.parametrize("n", [0, 1, 3, 4, 5, 17, 125, 126, 300, 70000])
def test_the_integer_mask_equals_the_bytewise_mask_of_rfc_6455(n):
    data, key = os.urandom(n), os.urandom(4)
    assert xor_mask(data, key) == bytes(b ^ key[i % 4] for i, b in enumerate(data))


def _pair():
    a, b = socket.socketpair()
    client = FastWebSocket(None, "can.binary+json.v1", sock=a)
    client.mask = True  # a client's frames are masked
    return client, WebSocket(None, "can.binary+json.v1", sock=b), FastWebSocket(None, "can.binary+json.v1", sock=b)


def test_frames_a_batch_writes_read_back_with_the_librarys_reader_and_ours():
    client, library_reader, our_reader = _pair()
    payloads = [bytearray(os.urandom(k)) for k in (0, 5, 21, 130, 200)]
    client.send_frames([(BINARY, p) for p in payloads])
    assert [library_reader.read_frame() for _ in payloads] == [(BINARY, p) for p in payloads]
    client.send_frames([(BINARY, p) for p in payloads])
    assert [our_reader.read_frame() for _ in payloads] == [(BINARY, p) for p in payloads]


def test_a_batch_over_the_bridge_reaches_another_client_whole_and_in_order(tmp_path):
    port = free_port()
    cfg = load_config(environ={}, overrides=[f"can.bridge_port={port}", f'can.bridge_token_file="{tmp_path}/t"',
                                             "can.bridge_channel=batch-test"])
    bridge = Bridge(cfg.can)
    try:
        url = f"ws://127.0.0.1:{port}/"
        sender = TokenRemoteBus(url, read_token(cfg.can.bridge_token_file))
        receiver = TokenRemoteBus(url, read_token(cfg.can.bridge_token_file))
        got: list[can.Message] = []
        stop = threading.Event()

        def rx():
            while not stop.is_set():
                m = receiver.recv(0.05)
                if m is not None:
                    got.append(m)
        t = threading.Thread(target=rx, daemon=True)
        t.start()
        msgs = [can.Message(arbitration_id=0x010 + i % 12 + 1, data=bytes([i % 256] * (i % 9)), is_extended_id=False)
                for i in range(300)]
        for k in range(0, 300, 13):
            sender.send_many(msgs[k:k + 13])
        wait_for(lambda: len(got) >= 300, 10, "300 frames at the other client")
        assert [(m.arbitration_id, bytes(m.data)) for m in got] == [(m.arbitration_id, bytes(m.data)) for m in msgs]
        stop.set()
        t.join(2)
        sender.shutdown()
        receiver.shutdown()
    finally:
        bridge.close()
