"""One arbiter between the behaviours and the servo driver: who commands which joints, right now.

The robot is split into channels (the head, each arm with its gripper, the base). A
behaviour claims a channel with a request - a function of time giving that channel's
wanted joint values - and releases it when done. A free channel goes back to its rest
pose (the base stands still), or holds where it is while the arbiter is told to hold. The
driver calls the arbiter once per command period; the trajectory generator after it makes
every change of owner or target smooth, so the head can search while an arm still returns.
"""
from __future__ import annotations

import enum
import logging
import math
import threading
from dataclasses import dataclass
from typing import Callable, Mapping

from common.joints import ARM_JOINTS, NEUTRAL_POSE_RAD, WHEELS

log = logging.getLogger(__name__)

#: A channel's wanted values at a monotonic time (s): positions (rad), wheel velocities (rad/s).
Request = Callable[[float], Mapping[str, float]]


class Channel(str, enum.Enum):
    HEAD = "head"
    RIGHT_ARM = "right_arm"
    LEFT_ARM = "left_arm"
    BASE = "base"


CHANNEL_JOINTS: dict[Channel, tuple[str, ...]] = {
    Channel.HEAD: ("head_pan", "head_tilt"),
    Channel.RIGHT_ARM: ARM_JOINTS["right"] + ("r_gripper",),
    Channel.LEFT_ARM: ARM_JOINTS["left"] + ("l_gripper",),
    Channel.BASE: tuple(w.name for w in WHEELS),
}

#: The arm channel of each arm name.
ARM_CHANNEL: dict[str, Channel] = {"right": Channel.RIGHT_ARM, "left": Channel.LEFT_ARM}

#: What a free channel asks for: the neutral pose, and the wheels standing still.
REST: dict[str, float] = dict(NEUTRAL_POSE_RAD) | {w.name: 0.0 for w in WHEELS}


def pose(values: Mapping[str, float]) -> Request:
    """A request that always asks for the same values."""
    frozen = dict(values)
    return lambda _now_s: frozen


@dataclass
class _Claim:
    owner: str
    request: Request


class Arbiter:
    """Channels, their owners and their requests; ``__call__(now_s)`` is the driver's trajectory source."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._claims: dict[Channel, _Claim] = {}
        self._free: dict[str, float] = dict(REST)
        self.request_errors = 0

    def claim(self, owner: str, channel: Channel, request: Request) -> None:
        """Give ``channel`` to ``owner`` (replacing any other owner) with this request."""
        with self._lock:
            self._claims[channel] = _Claim(owner, request)

    def release(self, owner: str, channels: tuple[Channel, ...] | None = None) -> None:
        """Free the channels ``owner`` holds (all of them by default); they go to their free pose."""
        with self._lock:
            for ch in list(self._claims):
                if self._claims[ch].owner == owner and (channels is None or ch in channels):
                    del self._claims[ch]

    def release_all(self) -> None:
        with self._lock:
            self._claims.clear()

    def hold(self, positions: Mapping[str, float | None]) -> None:
        """Free channels hold these positions (the measured pose) instead of going to rest."""
        with self._lock:
            for name, value in positions.items():
                if name in self._free and value is not None and math.isfinite(value):
                    self._free[name] = float(value)
            for w in WHEELS:
                self._free[w.name] = 0.0

    def rest(self) -> None:
        """Free channels go back to the rest pose."""
        with self._lock:
            self._free = dict(REST)

    def owner(self, channel: Channel) -> str | None:
        with self._lock:
            claim = self._claims.get(channel)
            return claim.owner if claim else None

    def owners(self) -> dict[str, str | None]:
        """For the state: each channel's owner."""
        with self._lock:
            return {ch.value: (self._claims[ch].owner if ch in self._claims else None) for ch in Channel}

    def __call__(self, now_s: float) -> dict[str, float]:
        """Every joint's wanted value at ``now_s``; a failing request leaves its channel free."""
        with self._lock:
            claims = dict(self._claims)
            out = dict(self._free)
        for channel, claim in claims.items():
            try:
                wanted = claim.request(now_s)
            except Exception:  # a behaviour bug must not stop the stream: that channel rests
                self.request_errors += 1
                log.exception("request of %s on %s failed; the channel is released", claim.owner, channel.value)
                self.release(claim.owner, (channel,))
                continue
            for name in CHANNEL_JOINTS[channel]:
                value = wanted.get(name)
                if value is not None:
                    out[name] = value
        return out
