"""What every behaviour is to the coordinator: enter/exit, perception in, a tick, a summary.

Behaviours never test a mode string: the coordinator decides what runs. A behaviour asks
for motion through the arbiter (its channels only) and may suggest the next behaviour from
what it saw (a person centred, a novel gesture, a person lost); the coordinator follows a
suggestion only under ``auto``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Protocol

from common.messages import HandSample, HumanObservation
from common.modes import BehaviourName
from motion_cpu.actuation.arbiter import Arbiter

Emit = Callable[..., None]
#: A suggestion's payload for search: the person was just lost from where the head looks now; look here first.
LOOK_HERE_FIRST = "look here first"


@dataclass(frozen=True)
class Suggestion:
    """A behaviour's view of what should run next, and why (the reason goes into the event)."""

    behaviour: BehaviourName
    reason: str
    #: Anything the next behaviour needs (e.g. the novel gesture an imitation trial learns from).
    payload: Any = None


@dataclass
class BehaviourContext:
    """What behaviours share: the arbiter, the measured joints, the event sink, the monotonic clock."""

    arbiter: Arbiter
    measured: Callable[[], Mapping[str, float | None]]
    emit: Emit
    clock: Callable[[], float]
    #: The latest human observation (any behaviour may read it; the coordinator writes it).
    human: HumanObservation | None = field(default=None)


class Behaviour(Protocol):
    """One of the robot's modes of behaviour (paper: human search, interaction, imitative learning)."""

    name: BehaviourName

    def enter(self, now_s: float, payload: Any = None) -> None:
        """Start: claim channels, reset what is per-visit."""

    def exit(self, now_s: float) -> None:
        """Stop: release every channel this behaviour holds; nothing it started keeps moving."""

    def on_hand(self, sample: HandSample) -> None:
        """One glove observation (hubot/sensing/hand), on the Zenoh thread: keep it short."""

    def on_human(self, obs: HumanObservation) -> None:
        """One human-search observation (hubot/sensing/human)."""

    def tick(self, now_s: float) -> Suggestion | None:
        """Periodic work (head servoing, sweeps, clips ending); may suggest the next behaviour."""

    def summary(self) -> dict[str, Any]:
        """For hubot/motion/state."""
