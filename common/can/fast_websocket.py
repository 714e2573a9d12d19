"""python-can-remote's WebSocket with the masking done on whole integers, several frames per write, and
buffered reads.

The library masks and unmasks a frame byte by byte in Python (RFC 6455 5.3: every client frame is
masked); at ~2,500 CAN frames a second that loop and one ``sendall`` per frame were a fifth of the
motion process's CPU. Here the mask is one XOR of two integers, and ``send_frames`` writes a batch
(one command cycle) in one system call. The library also reads each frame with a ``select`` and
two or three ``recv`` calls; here one ``recv`` takes whatever has arrived (a cycle's batch) and the
frames are parsed from that buffer. The bytes on the wire are the same. A frame longer than
``MAX_FRAME_BYTES`` (a CAN message is tens of bytes) closes the connection instead of being read.
"""
from __future__ import annotations

import os
import select
import struct
from typing import Iterable

import can
from can_remote.protocol import (BINARY_MESSAGE_TYPE, BINARY_MSG_STRUCT, IS_BRS, IS_ERROR_FRAME, IS_ESI,
                                 IS_EXTENDED_ID, IS_FD, IS_REMOTE_FRAME)
from can_remote.websocket import BINARY, WebSocket, WebsocketClosed

#: The longest WebSocket frame read (bytes): the bridge's messages are a CAN frame or a short JSON event.
MAX_FRAME_BYTES = 1 << 20
#: Bytes asked of the socket per read: a command cycle's batch is ~14 frames of ~40 bytes.
READ_CHUNK = 65536


def binary_message(msg: can.Message) -> bytes:
    """A CAN frame as python-can-remote's ``can.binary+json.v1`` message (the library's ``send_msg`` bytes)."""
    flags = ((IS_EXTENDED_ID if msg.is_extended_id else 0) | (IS_REMOTE_FRAME if msg.is_remote_frame else 0)
             | (IS_ERROR_FRAME if msg.is_error_frame else 0) | (IS_FD if msg.is_fd else 0)
             | (IS_BRS if msg.bitrate_switch else 0) | (IS_ESI if msg.error_state_indicator else 0))
    return bytes((BINARY_MESSAGE_TYPE,)) + BINARY_MSG_STRUCT.pack(msg.timestamp, msg.arbitration_id, msg.dlc,
                                                                  flags) + bytes(msg.data)


def xor_mask(data: bytes | bytearray, mask: bytes) -> bytes:
    """``data`` XOR the 4-byte ``mask`` repeated (RFC 6455 5.3), in one integer operation."""
    n = len(data)
    if n == 0:
        return b""
    key = (mask * (n // 4 + 1))[:n]
    return (int.from_bytes(data, "little") ^ int.from_bytes(key, "little")).to_bytes(n, "little")


class FastWebSocket(WebSocket):
    """The same protocol as ``can_remote.websocket.WebSocket``; faster masking, batched writes, buffered reads."""

    _rbuf: bytearray | None = None
    _rpos = 0

    def _buffered(self) -> int:
        return 0 if self._rbuf is None else len(self._rbuf) - self._rpos

    def wait(self, timeout=None) -> bool:
        """Data to read: already buffered, or on the socket within ``timeout`` s."""
        if self._buffered():
            return True
        return len(select.select([self.socket], [], [], timeout)[0]) > 0

    def _read_exactly(self, n: int) -> bytearray:
        """``n`` bytes from the buffer, filled from the socket (one ``recv`` takes all that has arrived)."""
        if self._rbuf is None:
            self._rbuf = bytearray()
        while len(self._rbuf) - self._rpos < n:
            if self._rpos:
                del self._rbuf[:self._rpos]
                self._rpos = 0
            chunk = self.socket.recv(max(READ_CHUNK, n - len(self._rbuf)))
            if not chunk:
                raise WebsocketClosed(1006, "Socket closed unexpectedly")
            self._rbuf += chunk
        out = self._rbuf[self._rpos:self._rpos + n]
        self._rpos += n
        return out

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
        if length > MAX_FRAME_BYTES:
            raise WebsocketClosed(1009, f"a {length}-byte frame: the longest read is {MAX_FRAME_BYTES}")
        mask = self._read_exactly(4) if b2 & 0x80 else None
        data = self._read_exactly(length)
        if mask is not None:
            data = bytearray(xor_mask(data, bytes(mask)))
        return opcode, data
