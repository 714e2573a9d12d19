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


def test_frames_split_across_reads_and_many_in_one_read_come_back_whole():
    """The reader's buffer: one recv may hold many frames, or a frame may arrive a few bytes at a time."""
    a, b = socket.socketpair()
    client = FastWebSocket(None, "can.binary+json.v1", sock=a)
    client.mask = True
    reader = FastWebSocket(None, "can.binary+json.v1", sock=b)
    payloads = [bytearray(os.urandom(k)) for k in (3, 0, 130, 70000, 7)]
    wire = b"".join(client.encode_frame(BINARY, p) for p in payloads)
    a.sendall(wire)  # all at once: the first read takes several frames
    assert [reader.read_frame() for _ in payloads] == [(BINARY, p) for p in payloads]
    assert not reader.wait(0.0)  # nothing left over

    def dribble() -> None:
        for i in range(0, len(wire), 7):  # 7 bytes at a time: headers and payloads split
            a.sendall(wire[i:i + 7])
    t = threading.Thread(target=dribble)
    t.start()
    assert [reader.read_frame() for _ in payloads] == [(BINARY, p) for p in payloads]
    t.join(5)


def test_a_frame_longer_than_the_limit_closes_the_connection_and_is_not_read():
    from can_remote.websocket import WebsocketClosed

    from common.can.fast_websocket import MAX_FRAME_BYTES

    a, b = socket.socketpair()
    reader = FastWebSocket(None, "can.binary+json.v1", sock=b)
    a.sendall(bytes((0x82, 127)) + (2 ** 62).to_bytes(8, "big"))  # a header announcing 4 EiB
    with pytest.raises(WebsocketClosed) as err:
        reader.read_frame()
    assert err.value.code == 1009 and f"the longest read is {MAX_FRAME_BYTES}" in err.value.reason
