"""Thin clients over the key space: mode, e-stop and status, for users without zenoh-cli."""
from __future__ import annotations

import contextlib
import json
import time
from typing import Callable, Iterator

import zenoh

from common.config import Config
from common.errors import HubotError, MessageError
from common.keys import PROCESSES, KeySpace
from common.messages import Event, MotionState, parse_estop, parse_mode
from common.zenoh_session import Inbox, alive_processes, get_one, open_session


#: With credentials (zenoh.password_file) the client waits this long for the entry to accept it, then says why not.
CONNECT_TIMEOUT_S = 5.0


class NotRunning(HubotError):
    """The process a command needs does not answer."""


def _open(cfg: Config) -> zenoh.Session:
    """A session as the configured user (zenoh.user / zenoh.password_file: docs/security.md), or none."""
    return open_session(cfg.zenoh, connect_timeout_s=CONNECT_TIMEOUT_S)


def _motion_state(session: zenoh.Session, keys: KeySpace, timeout_s: float = 2.0) -> MotionState:
    payload = get_one(session, keys.motion_state, timeout_s)
    if payload is None:
        raise NotRunning(f"no answer on {keys.motion_state}: is hubot-motion running and reachable?")
    return MotionState.decode(payload)


def _wait_for_motion(session: zenoh.Session, keys: KeySpace, deadline_s: float = 3.0) -> None:
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        if "motion" in alive_processes(session, keys.alive("motion"), timeout_s=0.5):
            return
    raise NotRunning("hubot-motion is not reachable at the entry endpoint (no liveliness token)")


def _put_and_confirm(cfg: Config, key_of: Callable[[KeySpace], str], word: str,
                     took: Callable[[MotionState], bool], what: str, deadline_s: float) -> MotionState:
    """Put a word, then poll the state queryable until ``took`` (a refused or dropped put exits 0 silently)."""
    keys = KeySpace(cfg.zenoh.prefix)
    session = _open(cfg)
    try:
        _wait_for_motion(session, keys)
        # Operator commands go ahead of data: real-time priority, express (not batched), never dropped.
        session.put(key_of(keys), word, congestion_control=zenoh.CongestionControl.BLOCK,
                    priority=zenoh.Priority.REAL_TIME, express=True)
        end = time.monotonic() + deadline_s
        while True:
            state = _motion_state(session, keys)
            if took(state):
                return state
            if time.monotonic() > end:
                who = f" (is user {cfg.zenoh.user!r} allowed to put {key_of(keys)} by the access control?)" \
                    if cfg.zenoh.authenticated else ""
                raise HubotError(f"{what} was sent but the state does not show it within {deadline_s} s{who}")
            time.sleep(0.05)
    finally:
        session.close()


def set_mode(cfg: Config, word: str, deadline_s: float = 3.0) -> MotionState:
    """Put the mode word and confirm it through the state queryable."""
    mode = parse_mode(word)
    return _put_and_confirm(cfg, lambda k: k.motion_mode, mode, lambda s: s.mode == mode, f"mode {mode}", deadline_s)


def estop(cfg: Config, word: str, deadline_s: float = 3.0) -> MotionState:
    """Engage or release the latched e-stop and confirm it in the state."""
    action = parse_estop(word)
    return _put_and_confirm(cfg, lambda k: k.motion_estop, action, lambda s: s.estop == (action == "engage"),
                            f"e-stop {action}", deadline_s)


def get_state(cfg: Config) -> MotionState:
    keys = KeySpace(cfg.zenoh.prefix)
    session = _open(cfg)
    try:
        _wait_for_motion(session, keys)
        return _motion_state(session, keys)
    finally:
        session.close()


def status(cfg: Config) -> dict:
    """Liveliness of every process and each one's state (None where it does not answer)."""
    keys = KeySpace(cfg.zenoh.prefix)
    session = _open(cfg)
    try:
        time.sleep(0.3)  # let the liveliness tokens of peers met through gossip arrive
        alive = alive_processes(session, keys.alive_all, timeout_s=1.0)
        out: dict = {"alive": {p: p in alive for p in PROCESSES if p != "canbus"}}
        for name, key in (("motion", keys.motion_state), ("sim", keys.sim_state), ("sensing", keys.sensing_state)):
            payload = get_one(session, key, timeout_s=1.5) if name in alive else None
            try:
                out[name] = None if payload is None else json.loads(payload)
            except ValueError as err:
                raise MessageError(f"{key}: answer is not JSON ({err})") from None
        return out
    finally:
        session.close()


def _format_event(event: Event) -> str:
    detail = " ".join(f"{k}={v}" for k, v in event.detail.items())
    return f"{time.strftime('%H:%M:%S', time.localtime(event.stamp))} {event.type} {detail}".rstrip()


@contextlib.contextmanager
def print_events(cfg: Config, prefix: str = "") -> Iterator[None]:
    """Print each event on hubot/motion/events as one line while the context is open."""
    keys = KeySpace(cfg.zenoh.prefix)
    session = _open(cfg)
    inbox = Inbox()
    try:
        inbox.subscribe(session, keys.motion_events, Event.decode, lambda e: print(prefix + _format_event(e), flush=True))
        # A reply from the motion process means it has also seen the subscription declared before.
        _wait_for_motion(session, keys)
        yield
    finally:
        session.close()
