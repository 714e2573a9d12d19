"""A minimal Foxglove WebSocket client for tests: advertise, subscribe, messages.

The protocol is ``foxglove.websocket.v1``; the SDK's server (foxglove-sdk 0.30.3) accepts it only under its
newer subprotocol name ``foxglove.sdk.v1`` (a client offering only the old name gets HTTP 400), so both are offered.

Text frames are JSON ops (``serverInfo``, ``advertise``, ...); a binary frame with opcode 0x01 is
one message: subscription id u32 LE, log time u64 LE, then the payload. ``stall()`` stops reading
with a small receive buffer, so the server's queue for this client fills as a stopped viewer's does.
"""
from __future__ import annotations

import json
import socket
import struct
import threading
import time
from collections import defaultdict

from websockets.sync.client import connect

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01


class FoxgloveClient:
    """Connects, records advertised channels and every message of the topics it subscribes to."""

    def __init__(self, url: str, *, recv_buffer: int | None = None, timeout_s: float = 10.0) -> None:
        host, port = url.removeprefix("ws://").rsplit(":", 1)
        sock = socket.create_connection((host, int(port)), timeout=timeout_s)
        if recv_buffer is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, recv_buffer)
        self._connection = connect(url, sock=sock, subprotocols=SUBPROTOCOLS, open_timeout=timeout_s,
                                   max_size=None, max_queue=4 if recv_buffer else 64)
        self.ws = self._connection.__enter__()
        self.channels: dict[str, dict] = {}
        self.messages: dict[str, list[tuple[int, bytes, float]]] = defaultdict(list)  # topic -> (log ns, data, arrival)
        self._subs: dict[int, str] = {}
        self._lock = threading.Lock()
        self._reading = threading.Event()
        self._reading.set()
        self._closed = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._closed:
            self._reading.wait()
            try:
                frame = self.ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:  # the connection closed: the test sees it as missing messages
                return
            if isinstance(frame, str):
                op = json.loads(frame)
                if op.get("op") == "advertise":
                    with self._lock:
                        for ch in op["channels"]:
                            self.channels[ch["topic"]] = ch
            elif frame and frame[0] == MESSAGE_DATA:
                sub_id, log_ns = struct.unpack_from("<IQ", frame, 1)
                with self._lock:
                    topic = self._subs.get(sub_id)
                    if topic is not None:
                        self.messages[topic].append((log_ns, bytes(frame[13:]), time.monotonic()))

    def advertised(self, topics) -> bool:
        with self._lock:
            return all(t in self.channels for t in topics)

    def subscribe(self, topics) -> None:
        subs = []
        with self._lock:
            for topic in topics:
                sid = len(self._subs) + 1
                self._subs[sid] = topic
                subs.append({"id": sid, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def received(self, topic: str, since_s: float = 0.0) -> list[bytes]:
        with self._lock:
            return [data for _, data, t in self.messages.get(topic, []) if t >= since_s]

    def stall(self) -> None:
        """Stop reading: frames pile up in the socket and then in the server's queue for this client."""
        self._reading.clear()

    def close(self) -> None:
        self._closed = True
        self._reading.set()
        try:
            self._connection.__exit__(None, None, None)
        except Exception:  # already closed by the server: nothing left to close
            pass
        self._thread.join(timeout=2.0)
