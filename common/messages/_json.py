"""Typed JSON messages: every subscriber decodes through ``decode`` and gets a MessageError on bad input.

``decode`` lets no other exception out: oversize payloads, NaN/Infinity, numbers too big for a
float or beyond 2**53, digit strings past Python's int limit and deep nesting are all MessageErrors.
"""
from __future__ import annotations

import dataclasses
import functools
import json
import math
import re
import types
import typing
from typing import Any, TypeVar, get_args, get_origin

import numpy as np

from common.errors import MessageError

T = TypeVar("T", bound="JsonMessage")
MAX_PAYLOAD_BYTES = 1 << 20
#: Integers must fit an IEEE double exactly (what every JSON reader agrees on).
MAX_ABS_INT = 2 ** 53
#: Longest integer literal read (digits): far below Python's 4300-digit int conversion limit.
MAX_INT_DIGITS = 20
#: Deepest nesting of arrays and objects a message may have.
MAX_DEPTH = 32


def _parse_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise MessageError(f"integer literal of {len(text)} characters is too long")
    value = int(text)
    if abs(value) > MAX_ABS_INT:
        raise MessageError(f"integer {value} is out of range (|n| <= 2**53)")
    return value


def _parse_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise MessageError(f"number {text[:40]!r} is out of range")
    return value


def _parse_constant(text: str) -> float:
    raise MessageError(f"{text} is not a finite number")


def _depth_ok(data: Any, limit: int) -> bool:
    """True when ``data`` nests arrays/objects at most ``limit`` deep (iterative: no recursion)."""
    todo = [(data, 1)]
    while todo:
        value, depth = todo.pop()
        if isinstance(value, (list, dict)):
            if depth > limit:
                return False
            todo.extend((v, depth + 1) for v in (value.values() if isinstance(value, dict) else value))
    return True


_STRINGS = re.compile(r'"(?:[^"\\]|\\.)*"')
#: More brackets than this in one payload is refused before parsing (no message needs a tenth of it).
MAX_BRACKETS = 4096


#: Each byte's change of nesting depth: +1 for an opening bracket, -1 for a closing one.
_DEPTH_STEP = np.zeros(256, np.int8)
_DEPTH_STEP[[ord("["), ord("{")]] = 1
_DEPTH_STEP[[ord("]"), ord("}")]] = -1


def _check_nesting(text: str, name: str) -> None:
    """Refuse deep nesting before the parser sees it: parsing thousands of levels can hold the
    interpreter for tens of milliseconds, long enough to starve the 100 Hz command thread.

    The depth is a running sum over the bytes outside strings, in numpy: a flood of bracket
    payloads is refused in ~20 us each (a Python scan took ~200 us, most of motion's time under it).
    """
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return
    bare = _STRINGS.sub("", text) if '"' in text else text
    steps = _DEPTH_STEP[np.frombuffer(bare.encode("utf-8", "surrogatepass"), np.uint8)]  # ASCII: never in a multibyte
    brackets = int(np.count_nonzero(steps))
    if brackets > MAX_BRACKETS:
        raise MessageError(f"{name}: payload has {brackets} brackets (more than {MAX_BRACKETS})")
    if int(np.cumsum(steps, dtype=np.int32).max()) > MAX_DEPTH:
        raise MessageError(f"{name}: payload nests deeper than {MAX_DEPTH} levels")


def loads(payload: Any, name: str, max_bytes: int = MAX_PAYLOAD_BYTES) -> Any:
    """Parse a JSON payload (bytes or str) strictly; raise MessageError naming ``name`` on any problem."""
    if isinstance(payload, (bytes, bytearray, memoryview)):
        if len(payload) > max_bytes:
            raise MessageError(f"{name}: payload of {len(payload)} bytes is larger than {max_bytes}")
        try:
            payload = bytes(payload).decode("utf-8")
        except UnicodeDecodeError:
            raise MessageError(f"{name}: payload is not UTF-8 text") from None
    elif isinstance(payload, str):
        if len(payload) > max_bytes:
            raise MessageError(f"{name}: payload of {len(payload)} characters is larger than {max_bytes}")
    else:
        raise MessageError(f"{name}: payload must be bytes or text, got {type(payload).__name__}")
    _check_nesting(payload, name)
    try:
        data = json.loads(payload, parse_int=_parse_int, parse_float=_parse_float, parse_constant=_parse_constant)
    except json.JSONDecodeError as err:
        raise MessageError(f"{name}: payload is not JSON ({err.msg} at char {err.pos})") from None
    except MessageError as err:
        raise MessageError(f"{name}: {err}") from None
    except RecursionError:
        raise MessageError(f"{name}: payload nests deeper than {MAX_DEPTH} levels") from None
    except ValueError as err:  # e.g. a string escape the decoder refuses
        raise MessageError(f"{name}: payload is not valid JSON ({str(err)[:80]})") from None
    if not _depth_ok(data, MAX_DEPTH):
        raise MessageError(f"{name}: payload nests deeper than {MAX_DEPTH} levels")
    return data


def _short(value: Any) -> str:
    """A bounded repr for error messages (a rejected payload may be a megabyte)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_ABS_INT:
        return "an integer too large"
    text = repr(value) if not isinstance(value, (list, dict)) else type(value).__name__
    return text if len(text) <= 60 else text[:57] + "..."


def _check(value: Any, tp: Any, where: str) -> Any:
    """Check ``value`` against a type annotation; return it (ints widened to float where asked)."""
    origin = get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        for option in get_args(tp):
            try:
                return _check(value, option, where)
            except MessageError:
                continue
        raise MessageError(f"{where}: {_short(value)} is none of the allowed types")
    if tp is type(None):
        if value is not None:
            raise MessageError(f"{where}: expected null, got {_short(value)}")
        return None
    if tp is bool:
        if not isinstance(value, bool):
            raise MessageError(f"{where}: expected true/false, got {_short(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int) or abs(value) > MAX_ABS_INT:
            raise MessageError(f"{where}: expected an integer (|n| <= 2**53), got {_short(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or abs(value) > 1e300 \
                or not math.isfinite(value):
            raise MessageError(f"{where}: expected a finite number, got {_short(value)}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise MessageError(f"{where}: expected a string, got {_short(value)}")
        return value
    if origin is list:
        (item,) = get_args(tp)
        if not isinstance(value, list):
            raise MessageError(f"{where}: expected a list, got {_short(value)}")
        return [_check(v, item, f"{where}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        key_tp, val_tp = get_args(tp)
        if not isinstance(value, dict):
            raise MessageError(f"{where}: expected an object, got {_short(value)}")
        return {k: _check(v, val_tp, f"{where}.{k}" if k.isidentifier() else f"{where}[{_short(k)}]")
                for k, v in value.items()}
    if tp is Any:
        return value
    raise TypeError(f"unsupported annotation {tp!r} at {where}")  # a programming error, not bad input


@functools.lru_cache(maxsize=None)
def _schema(cls: type) -> tuple[dict[str, Any], dict[str, dataclasses.Field]]:
    """A message class's resolved annotations and fields, computed once."""
    return typing.get_type_hints(cls), {f.name: f for f in dataclasses.fields(cls)}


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
        data = loads(payload, name)
        if not isinstance(data, dict):
            raise MessageError(f"{name}: payload must be a JSON object, got {type(data).__name__}")
        hints, fields = _schema(cls)
        unknown = set(data) - set(fields)
        if unknown:
            listed = ", ".join(_short(k) for k in sorted(unknown)[:5])
            raise MessageError(f"{name}: unknown field(s) {listed[:120]}{' ...' if len(unknown) > 5 else ''}")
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
