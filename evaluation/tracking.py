"""Scoring a tracker against sim truth: glove pixel error, found rates, person-box IoU (tests and bench)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


def iou(a: list[float] | None, b: list[float] | None) -> float:
    """Intersection over union of two [x, y, w, h] boxes (0 when either is missing)."""
    if a is None or b is None:
        return 0.0
    ax1, ay1, bx1, by1 = a[0] + a[2], a[1] + a[3], b[0] + b[2], b[1] + b[3]
    iw = max(0.0, min(ax1, bx1) - max(a[0], b[0]))
    ih = max(0.0, min(ay1, by1) - max(a[1], b[1]))
    inter = iw * ih
    union = a[2] * a[3] + b[2] * b[3] - inter
    return inter / union if union > 0 else 0.0


@dataclass
class GloveScore:
    """Per-frame outcomes of a glove tracker against truth, and the summary figures."""

    errors_px: list[float] = field(default_factory=list)   # visible frames where found
    visible: int = 0
    found_when_visible: int = 0
    hidden: int = 0
    silent_when_hidden: int = 0

    def add(self, found: bool, u: float | None, v: float | None, glove: dict[str, Any] | None) -> float | None:
        """Score one frame; returns the pixel error when the glove was visible and found."""
        if glove is not None and glove.get("visible"):
            self.visible += 1
            if found:
                self.found_when_visible += 1
                err = float(np.hypot(u - glove["u"], v - glove["v"]))
                self.errors_px.append(err)
                return err
            return None
        self.hidden += 1
        self.silent_when_hidden += int(not found)
        return None

    def summary(self) -> dict[str, float]:
        e = np.array(self.errors_px) if self.errors_px else np.array([np.inf])
        return {
            "median_px": float(np.median(e)), "p95_px": float(np.percentile(e, 95)),
            "found_rate": self.found_when_visible / self.visible if self.visible else float("nan"),
            "silent_rate": self.silent_when_hidden / self.hidden if self.hidden else float("nan"),
            "visible_frames": self.visible, "hidden_frames": self.hidden,
        }
