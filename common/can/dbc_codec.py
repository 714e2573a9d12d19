"""A DBC message's signals packed and unpacked with integer shifts, laid out once from cantools' parsed database.

cantools stays the reader of the DBC (the single source of truth); this only replays the layout
it parsed: each signal's start bit, length, sign, scale, offset and range. A frame is one
little-endian integer, so encoding is a shift and a mask per signal: about a fifth of
``cantools.Message.encode``'s time, which the command cycle pays 14 times per period. The
bytes are cantools' own (``tests/foundation/test_can_protocol.py`` compares them on random values).
"""
from __future__ import annotations

from dataclasses import dataclass

from common.errors import CanFrameError


@dataclass(frozen=True)
class SignalLayout:
    """One signal: its place in the frame's little-endian integer and its linear scaling."""

    name: str
    start: int
    length: int
    signed: bool
    scale: float
    offset: float
    minimum: float
    maximum: float

    @property
    def mask(self) -> int:
        return (1 << self.length) - 1


class MessageLayout:
    """Encode/decode one DBC message (Intel byte order only, as every message of ours is)."""

    def __init__(self, message) -> None:
        self.name, self.frame_id, self.length = message.name, message.frame_id, message.length
        fields = []
        for s in message.signals:
            if s.byte_order != "little_endian" or s.is_float or s.is_multiplexer or s.multiplexer_ids:
                raise ValueError(f"{message.name}.{s.name}: only plain little-endian integer signals are laid out")
            lo = s.minimum if s.minimum is not None else -float("inf")
            hi = s.maximum if s.maximum is not None else float("inf")
            fields.append(SignalLayout(s.name, s.start, s.length, s.is_signed, float(s.scale), float(s.offset), lo, hi))
        self.fields = tuple(fields)
        self._plan = tuple((f.name, f.start, f.mask, f.scale, f.offset, f.minimum, f.maximum) for f in self.fields)
        self._unplan = tuple((f.name, f.start, f.mask, f.length, f.signed, f.scale, f.offset,
                              f.scale == 1.0 and f.offset == 0.0) for f in self.fields)

    def encode(self, values: dict[str, float]) -> bytes:
        """The frame's data for these physical values (every signal; each within its DBC range)."""
        word = 0
        for name, start, mask, scale, offset, lo, hi in self._plan:
            value = values[name]
            if not lo <= value <= hi:
                raise CanFrameError(f"{self.name}.{name} = {value!r}: outside the DBC's range [{lo}, {hi}]")
            word |= (round((value - offset) / scale) & mask) << start
        return word.to_bytes(self.length, "little")

    def decode(self, data: bytes) -> dict[str, float]:
        """Physical values of every signal (ints where the scaling is 1 and 0, as cantools gives)."""
        if len(data) != self.length:
            raise CanFrameError(f"{self.name}: {len(data)} data bytes, expected {self.length}")
        word = int.from_bytes(data, "little")
        out = {}
        for name, start, mask, length, signed, scale, offset, plain in self._unplan:
            raw = (word >> start) & mask
            if signed and raw >> (length - 1):
                raw -= 1 << length
            out[name] = raw if plain else raw * scale + offset
        return out
