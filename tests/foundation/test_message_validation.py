"""Every decoder in common.messages turns any payload into a message or a MessageError, nothing else."""
from __future__ import annotations

import importlib
import inspect
import json
import math
import pkgutil
import struct
import threading
import types
import typing

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import common.messages as messages
from common.errors import MessageError
from common.messages import CameraFrame, JsonMessage
from common.messages._json import MAX_DEPTH, MAX_PAYLOAD_BYTES, loads


def _discover() -> tuple[list[type], dict[str, typing.Callable]]:
    """Every JsonMessage subclass and every other decoder (``decode`` classmethods, ``parse_*``) in common.messages."""
    decoders: dict[str, typing.Callable] = {}
    for info in pkgutil.iter_modules(messages.__path__):
        module = importlib.import_module(f"common.messages.{info.name}")
        for name, obj in vars(module).items():
            if getattr(obj, "__module__", None) != module.__name__:
                continue
            if inspect.isclass(obj) and obj is not JsonMessage and callable(getattr(obj, "decode", None)):
                decoders[name] = obj.decode
            elif inspect.isfunction(obj) and name.startswith("parse_"):
                decoders[name] = obj
    out, todo = [], list(JsonMessage.__subclasses__())
    while todo:
        cls = todo.pop()
        out.append(cls)
        todo.extend(cls.__subclasses__())
    return sorted(set(out), key=lambda c: c.__name__), decoders


JSON_CLASSES, DECODERS = _discover()


def test_every_decoder_is_found():
    """The property tests below cover at least the messages of docs/keys.md (so they cannot pass vacuously)."""
    assert {"CameraFrame", "parse_mode", "parse_estop", "Event", "MotionState", "HandSample", "HumanObservation",
            "SensingState", "SimTruth", "SimState"} <= set(DECODERS)
    assert {c.__name__ for c in JSON_CLASSES} <= set(DECODERS)

#: JSON values including the nasty ones: NaN, infinities, integers past 2**63, long strings.
json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.integers(min_value=2**60, max_value=2**400)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=30),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=10), inner, max_size=5),
    max_leaves=25)


def _valid_for(tp) -> st.SearchStrategy:
    """Values of an annotation's type (the decoder may still refuse them in validate())."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        return st.one_of([_valid_for(a) for a in typing.get_args(tp)])
    if tp is type(None):
        return st.none()
    if tp is bool:
        return st.booleans()
    if tp is int:
        return st.integers(-10**6, 10**6)
    if tp is float:
        return st.floats(-1e6, 1e6, allow_nan=False)
    if tp is str:
        return st.text(max_size=12)
    if origin is list:
        return st.lists(_valid_for(typing.get_args(tp)[0]), max_size=5)
    if origin is dict:
        return st.dictionaries(st.text(max_size=8), _valid_for(typing.get_args(tp)[1]), max_size=4)
    return json_values


@st.composite
def mutated_objects(draw, cls: type) -> dict:
    """A well-typed object of ``cls`` with some fields replaced by arbitrary JSON (NaN stamps, huge ints, ...)."""
    hints = typing.get_type_hints(cls)
    obj = {name: draw(_valid_for(tp)) for name, tp in hints.items() if not name.isupper()}
    for name in draw(st.lists(st.sampled_from(sorted(obj)), max_size=3)) if obj else []:
        obj[name] = draw(json_values)
    return obj


def _nasty_texts() -> list[str]:
    return [
        '{"stamp": NaN}', '{"stamp": Infinity}', '{"stamp": -Infinity}', '{"stamp": 1e999}', '{"frame": 1e400}',
        '{"frame": ' + "9" * 5000 + "}", '{"stamp": ' + "9" * 5000 + "}", '{"frame": ' + "1" * 400 + "}",
        '{"frame": -' + "1" * 30 + "}", "[" * 100_000 + "]" * 100_000, '{"a":' * 50_000 + "1" + "}" * 50_000,
        '{"detail": ' + "[" * 40 + "]" * 40 + "}", '"\\ud800"', '{"stamp": 1.' + "0" * 100_000 + "}",
        "", "null", "[]", "3", '"text"', "\x00", "{" + " " * 10 + "}",
    ]


@pytest.mark.parametrize("text, nests_too_deep", [
    ("[" * MAX_DEPTH + "]" * MAX_DEPTH, False),
    ("[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1), True),
    ("[" * (MAX_DEPTH + 1), True),  # never closed: the parser would recurse on it
    ('{"a": "' + "[" * 500 + '", "b": [1, [2]]}', False),  # brackets inside a string are text
    ('{"a": "\\"' + "[" * 10 + '", "b": ' + "[" * (MAX_DEPTH) + "]" * MAX_DEPTH + "}", True),
    ("[" + "[1], " * 500 + "[]]", False),  # wide, not deep
    ("\u00e9" + "[" * (MAX_DEPTH + 1), True),
])
def test_nesting_is_refused_beyond_the_depth_limit_only(text, nests_too_deep):
    try:
        loads(text, "T")
    except MessageError as err:
        assert ("nests deeper" in str(err)) is nests_too_deep, str(err)
    else:
        assert not nests_too_deep


def _assert_message_or_error(decoder, payload) -> None:
    try:
        decoder(payload)
    except MessageError as err:
        assert "\n" not in str(err) and len(str(err)) < 400, str(err)[:400]


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_nasty_payloads_are_message_errors(name):
    decoder = DECODERS[name]
    for text in _nasty_texts():
        for payload in (text, text.encode("utf-8", "surrogatepass")):
            _assert_message_or_error(decoder, payload)
    for payload in (b"x" * (MAX_PAYLOAD_BYTES + 1), "x" * (MAX_PAYLOAD_BYTES + 1), 12, None, 10**12, [b"a"]):
        with pytest.raises(MessageError):
            decoder(payload)


@pytest.mark.parametrize("cls", JSON_CLASSES, ids=lambda c: c.__name__)
def test_non_finite_and_out_of_range_numbers_in_every_numeric_field_are_refused(cls):
    """A NaN stamp, an infinite position or a 400-digit frame number never becomes a message."""
    hints = typing.get_type_hints(cls)
    numeric = [n for n, tp in hints.items() if tp in (int, float) or tp in (int | None, float | None)]
    for field in numeric:
        for literal in ("NaN", "Infinity", "-Infinity", "1e999", "1" * 400, "9" * 5000):
            with pytest.raises(MessageError):
                cls.decode(f'{{"{field}": {literal}}}')


def test_a_non_finite_camera_stamp_is_refused():
    header = struct.Struct("<4sBBHHHId")
    for stamp in (math.nan, math.inf, -math.inf):
        payload = header.pack(b"HBCF", 1, 3, 0, 2, 2, 0, stamp) + bytes(12)
        with pytest.raises(MessageError, match="stamp"):
            CameraFrame.decode(payload)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(DECODERS)), payload=st.binary(max_size=200))
def test_random_bytes(name, payload):
    _assert_message_or_error(DECODERS[name], payload)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(DECODERS)), value=json_values)
def test_random_json(name, value):
    text = json.dumps(value)  # NaN and Infinity come out as the JavaScript literals a sender may use
    _assert_message_or_error(DECODERS[name], text)
    _assert_message_or_error(DECODERS[name], text.encode())


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
@pytest.mark.parametrize("cls", JSON_CLASSES, ids=lambda c: c.__name__)
def test_mutated_messages(cls, data):
    """Well-formed objects with some fields swapped for arbitrary JSON: a message (re-encodable) or a MessageError."""
    obj = data.draw(mutated_objects(cls))
    try:
        msg = cls.decode(json.dumps(obj))
    except MessageError:
        return
    assert cls.decode(msg.encode()) == msg  # what was accepted is finite and round-trips


def test_an_inbox_counts_every_malformed_payload_and_keeps_the_good_ones():
    """Through a real Zenoh session: nasty payloads are counted as rejected, a good one still arrives."""
    from common.config import load_config
    from common.zenoh_session import Inbox, open_session
    from helpers import free_port, wait_for

    port = free_port()
    cfg = load_config(overrides=[f'zenoh.entry="tcp/127.0.0.1:{port}"'], environ={}).zenoh
    listener, talker = open_session(cfg, role="listen"), None
    try:
        talker = open_session(cfg)
        inbox, got, lock = Inbox(), [], threading.Lock()

        def keep(msg):
            with lock:
                got.append(msg)
        sub = inbox.subscribe(listener, "test/hand", messages.HandSample.decode, keep)
        import zenoh
        pub = talker.declare_publisher("test/hand", congestion_control=zenoh.CongestionControl.BLOCK)  # none dropped
        good = messages.HandSample(frame=1, stamp=2.0, found=True, u=3.0, v=4.0).encode()
        wait_for(lambda: pub.put(good) or bool(got), 10, "the subscriber to see a good sample")
        bad = [t.encode("utf-8", "surrogatepass") for t in _nasty_texts() if len(t) < 200_000]
        bad += [b'{"frame":1,"stamp":NaN,"found":false}', b'{"frame":' + b"9" * 5000 + b',"stamp":0,"found":false}']
        before = inbox.total_rejected
        for payload in bad:
            pub.put(payload)
        wait_for(lambda: inbox.total_rejected - before == len(bad), 30,
                 f"all {len(bad)} bad payloads to be counted (so far {inbox.total_rejected - before})")
        pub.put(good)
        wait_for(lambda: len(got) >= 2, 10, "a good sample after the flood")
        sub.undeclare()
    finally:
        if talker is not None:
            talker.close()
        listener.close()
