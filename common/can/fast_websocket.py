"""python-can-remote's WebSocket with the masking done on whole integers, and several frames per write.

The library masks and unmasks a frame byte by byte in Python (RFC 6455 5.3: every client frame is
masked); at ~2,500 CAN frames a second that loop and one ``sendall`` per frame were a fifth of the
motion process's CPU. Here the mask is one XOR of two integers, and ``send_frames`` writes a batch
(one command cycle) in one system call. The bytes on the wire are the same.
"""
from __future__ import annotations

import os
import struct
from typing import Iterable

from can_remote.websocket import BINARY, WebSocket


def xor_mask(data: bytes | bytearray, mask: bytes) -> bytes:
    """``data`` XOR the 4-byte ``mask`` repeated (RFC 6455 5.3), in one integer operation."""
    n = len(data)
    if n == 0:
        return b""
    key = (mask * (n // 4 + 1))[:n]
    return (int.from_bytes(data, "little") ^ int.from_bytes(key, "little")).to_bytes(n, "little")


class FastWebSocket(WebSocket):
    """The same protocol as ``can_remote.websocket.WebSocket``; faster masking, batched writes."""

    def encode_frame(self, opcode: int, data: bytes | bytearray = b"") -> bytes:
        length = len(data)
        if length <= 125:
            header = bytearray((opcode | 0x80, length))
        elif length <= 65535:
            header = bytearray((opcode | 0x80, 126)) + struct.pack(">H", length)
        else:
            header = bytearray((opcode | 0x80, 127)) + struct.pack(">Q", length)
        if not self.mask:
            return bytes(header) + bytes(data)
        key = os.urandom(4)
        header[1] |= 0x80
        return bytes(header) + key + xor_mask(data, key)

    def send_frame(self, opcode, data=b""):
        self.send_frames([(opcode, data)])

    def send_frames(self, frames: Iterable[tuple[int, bytes | bytearray]]) -> None:
        """Several frames in one write (under the send lock, so another sender's frame never lands inside)."""
        payload = b"".join(self.encode_frame(opcode, data) for opcode, data in frames)
        with self._send_lock:
            if not self.closed:
                self.socket.sendall(payload)

    def send_binary_many(self, payloads: Iterable[bytes | bytearray]) -> None:
        self.send_frames((BINARY, p) for p in payloads)

    def read_frame(self):
        b1, b2 = self._read_exactly(2)
        opcode = b1 & 0xF
        length = b2 & 0x7F
        if length == 126:
            length, = struct.unpack(">H", self._read_exactly(2))
        elif length == 127:
            length, = struct.unpack(">Q", self._read_exactly(8))
        mask = self._read_exactly(4) if b2 & 0x80 else None
        data = self._read_exactly(length)
        if mask is not None:
            data = bytearray(xor_mask(data, bytes(mask)))
        return opcode, data
