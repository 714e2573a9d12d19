"""The operator's modes and the behaviours they run: the one list every parser, config and CLI derives from."""
from __future__ import annotations

from enum import Enum


class Mode(str, Enum):
    """What the operator asks for on hubot/motion/mode. ``auto`` lets perception choose the behaviour."""

    SEARCH = "search"
    INTERACTION = "interaction"
    IMITATION = "imitation"
    AUTO = "auto"

    def __str__(self) -> str:
        return self.value


class BehaviourName(str, Enum):
    """A behaviour the coordinator runs; every mode but ``auto`` pins one of them."""

    SEARCH = "search"
    INTERACTION = "interaction"
    IMITATION = "imitation"
    IDLE = "idle"  # nothing runs: e-stop latched, or the servos are lost

    def __str__(self) -> str:
        return self.value


#: Mode words in the order the docs list them.
MODE_WORDS: tuple[str, ...] = tuple(m.value for m in Mode)
