"""The operator's mode and the behaviour actually running (they differ under ``auto``)."""
from __future__ import annotations

import threading
from dataclasses import dataclass, field

from common.config.motion import MODES

BEHAVIOURS = ("search", "interaction", "imitation")


@dataclass
class ModeState:
    """Requested mode and running behaviour; ``auto`` starts in search and lets perception decide."""

    mode: str = "auto"
    behaviour: str = "search"
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode {self.mode!r} is not one of {MODES}")
        self.behaviour = "search" if self.mode == "auto" else self.mode

    def set_mode(self, mode: str) -> tuple[str, str]:
        """Switch the requested mode; return (previous mode, new behaviour)."""
        with self._lock:
            previous = self.mode
            self.mode = mode
            if mode != "auto":
                self.behaviour = mode
            elif previous != "auto":
                self.behaviour = "search"
            return previous, self.behaviour

    def fall_back(self) -> str:
        """A peer the behaviours need is gone: run human search (the requested mode stays)."""
        with self._lock:
            self.behaviour = "search"
            return self.behaviour

    def snapshot(self) -> tuple[str, str]:
        with self._lock:
            return self.mode, self.behaviour
