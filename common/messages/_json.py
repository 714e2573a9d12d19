"""Typed JSON messages: every subscriber decodes through ``decode`` and gets a MessageError on bad input."""
from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from typing import Any, TypeVar, get_args, get_origin

from common.errors import MessageError

T = TypeVar("T", bound="JsonMessage")
MAX_PAYLOAD_BYTES = 1 << 20


def _check(value: Any, tp: Any, where: str) -> Any:
    """Check ``value`` against a type annotation; return it (ints widened to float where asked)."""
    origin = get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        errors = []
        for option in get_args(tp):
            try:
                return _check(value, option, where)
            except MessageError as err:
                errors.append(str(err))
        raise MessageError(f"{where}: {value!r} is none of the allowed types")
    if tp is type(None):
        if value is not None:
            raise MessageError(f"{where}: expected null, got {value!r}")
        return None
    if tp is bool:
        if not isinstance(value, bool):
            raise MessageError(f"{where}: expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise MessageError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise MessageError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise MessageError(f"{where}: expected a string, got {value!r}")
        return value
    if origin is list:
        (item,) = get_args(tp)
        if not isinstance(value, list):
            raise MessageError(f"{where}: expected a list, got {value!r}")
        return [_check(v, item, f"{where}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        key_tp, val_tp = get_args(tp)
        if not isinstance(value, dict):
            raise MessageError(f"{where}: expected an object, got {value!r}")
        return {k: _check(v, val_tp, f"{where}.{k}") for k, v in value.items()}
    if tp is Any:
        return value
    raise TypeError(f"unsupported annotation {tp!r} at {where}")  # a programming error, not bad input


class JsonMessage:
    """Base of the JSON messages: ``encode()`` to UTF-8 bytes, ``decode(payload)`` with validation."""

    #: Lengths of fixed-size list fields, e.g. {"bbox": 4}.
    FIXED_LENGTHS: typing.ClassVar[dict[str, int]] = {}

    def validate(self) -> None:
        """Extra checks a message class adds (ranges, enums); raise MessageError."""

    def encode(self) -> bytes:
        return json.dumps(dataclasses.asdict(self), separators=(",", ":")).encode()  # type: ignore[call-overload]

    @classmethod
    def decode(cls: type[T], payload: bytes | str) -> T:
        """Parse and validate a payload; raise MessageError saying what was wrong."""
        name = cls.__name__
        if isinstance(payload, (bytes, bytearray, memoryview)):
            if len(payload) > MAX_PAYLOAD_BYTES:
                raise MessageError(f"{name}: payload of {len(payload)} bytes is larger than {MAX_PAYLOAD_BYTES}")
            try:
                payload = bytes(payload).decode("utf-8")
            except UnicodeDecodeError:
                raise MessageError(f"{name}: payload is not UTF-8 text") from None
        try:
            data = json.loads(payload)
        except json.JSONDecodeError as err:
            raise MessageError(f"{name}: payload is not JSON ({err.msg} at char {err.pos})") from None
        if not isinstance(data, dict):
            raise MessageError(f"{name}: payload must be a JSON object, got {type(data).__name__}")
        hints = typing.get_type_hints(cls)
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = set(data) - set(fields)
        if unknown:
            raise MessageError(f"{name}: unknown field(s) {', '.join(sorted(unknown))}")
        values = {}
        for fname, fld in fields.items():
            if fname not in data:
                if fld.default is dataclasses.MISSING and fld.default_factory is dataclasses.MISSING:
                    raise MessageError(f"{name}: missing field {fname!r}")
                continue
            values[fname] = _check(data[fname], hints[fname], f"{name}.{fname}")
            want = cls.FIXED_LENGTHS.get(fname)
            if want is not None and values[fname] is not None and len(values[fname]) != want:
                raise MessageError(f"{name}.{fname}: expected {want} numbers, got {len(values[fname])}")
        msg = cls(**values)
        msg.validate()
        return msg
