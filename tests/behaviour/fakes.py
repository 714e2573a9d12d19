"""Fakes for behaviour-layer tests: a clock, a behaviour that records its calls and suggests on cue."""
from __future__ import annotations

from typing import Any

from common.modes import BehaviourName
from motion_cpu.actuation.arbiter import Arbiter, Channel, pose
from motion_cpu.behaviour.base import BehaviourContext, Suggestion


class FakeClock:
    def __init__(self, t_s: float = 100.0) -> None:
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s

    def advance(self, dt_s: float) -> float:
        self.t_s += dt_s
        return self.t_s


class FakeBehaviour:
    """Claims its channels with fixed poses on enter; ``suggest`` is returned by the next tick."""

    def __init__(self, name: BehaviourName, ctx: BehaviourContext, targets: dict[Channel, dict[str, float]]) -> None:
        self.name, self.ctx, self.targets = name, ctx, targets
        self.calls: list[tuple[str, Any]] = []
        self.suggest: Suggestion | None = None
        self.hands = 0

    def enter(self, now_s: float, payload: Any = None) -> None:
        self.calls.append(("enter", payload))
        for channel, values in self.targets.items():
            self.ctx.arbiter.claim(self.name.value, channel, pose(values))

    def exit(self, now_s: float) -> None:
        self.calls.append(("exit", None))
        self.ctx.arbiter.release(self.name.value)

    def on_hand(self, sample) -> None:
        self.hands += 1

    def on_human(self, obs) -> None:
        pass

    def tick(self, now_s: float) -> Suggestion | None:
        s, self.suggest = self.suggest, None
        return s

    def summary(self) -> dict:
        return {"calls": len(self.calls)}


def make_context(clock: FakeClock, measured: dict[str, float] | None = None) -> tuple[BehaviourContext, list]:
    events: list[tuple[str, dict]] = []
    arbiter = Arbiter()
    ctx = BehaviourContext(arbiter, lambda: dict(measured or {}), lambda kind, **d: events.append((kind, d)), clock)
    return ctx, events
