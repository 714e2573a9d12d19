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


#: Below this fraction of its disc showing, a frame has no glove at all (between it and "visible": partly hidden).
ABSENT_FRACTION = 0.15
#: A glove reported further than this many glove radii from the real one is a false glove (something else).
FALSE_RADII = 3.0


def false_glove(found: bool, u: float | None, v: float | None, glove: dict[str, Any] | None) -> bool:
    """A reported glove that is not the glove: found while none of it shows, or found far from it (a sliver
    of the glove at the image's edge, found where it is, is the glove)."""
    if not found:
        return False
    if glove is None or glove.get("fraction", 0.0) <= 0.0:
        return True
    return float(np.hypot(u - glove["u"], v - glove["v"])) > FALSE_RADII * max(glove["radius_px"], 1.0)


@dataclass
class GloveScore:
    """Per-frame outcomes of a glove tracker against truth, and the summary figures."""

    errors_px: list[float] = field(default_factory=list)   # visible frames where found
    visible: int = 0
    found_when_visible: int = 0
    hidden: int = 0
    silent_when_hidden: int = 0
    absent: int = 0              # hidden frames where (almost) none of the glove shows
    false_when_absent: int = 0   # ... and the tracker reported a glove
    absent_other_in_view: int = 0   # absent frames with a second blue object in view
    false_other_in_view: int = 0
    false_gloves: int = 0        # any frame: a glove reported where none shows or far from it (``false_glove``)

    def add(self, found: bool, u: float | None, v: float | None, glove: dict[str, Any] | None,
            other: dict[str, Any] | None = None) -> float | None:
        """Score one frame; returns the pixel error when the glove was visible and found.

        ``other`` is the truth of a second blue object (``in_view``), if the scene has one.
        """
        self.false_gloves += int(false_glove(found, u, v, glove))
        if glove is None or glove.get("fraction", 0.0) < ABSENT_FRACTION:
            self.absent += 1
            self.false_when_absent += int(found)
            if other is not None and other.get("in_view"):
                self.absent_other_in_view += 1
                self.false_other_in_view += int(found)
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
            "median_px": float(np.median(e)), "p95_px": float(np.percentile(e, 95)) if self.errors_px else float("inf"),
            "found_rate": self.found_when_visible / self.visible if self.visible else float("nan"),
            "silent_rate": self.silent_when_hidden / self.hidden if self.hidden else float("nan"),
            "false_rate": self.false_when_absent / self.absent if self.absent else float("nan"),
            "false_rate_other_in_view": (self.false_other_in_view / self.absent_other_in_view
                                         if self.absent_other_in_view else float("nan")),
            "visible_frames": self.visible, "hidden_frames": self.hidden, "absent_frames": self.absent,
            "absent_other_in_view_frames": self.absent_other_in_view,
            "false_glove_rate": self.false_gloves / max(self.visible + self.hidden, 1),
            "false_glove_frames": self.false_gloves,
        }


def disc_mask(u: float, v: float, r: float, shape: tuple[int, int] = (120, 160)) -> np.ndarray:
    """A 0/1 mask with a filled disc centred at (u, v) (pixel j spans [j, j+1)), drawn at 1/8 px."""
    import cv2

    mask = np.zeros(shape, np.uint8)
    cv2.circle(mask, (int(round((u - 0.5) * 8)), int(round((v - 0.5) * 8))), int(r * 8), 1, -1, shift=3)
    return mask


def track_disc(ga: Any, seed: int, speckle: float = 0.0, random_sampling: bool = False,
               radius_px: float = 7.0, frames: int = 150) -> dict[str, float]:
    """SSGA-1 on a disc moving 2.6 px per frame along a circle, optionally with blue speckle in the mask.

    ``random_sampling`` drops the population every frame (pair it with ``immigrants = 1``): the same
    number of templates drawn afresh. Returns the median error of the best template's centre and
    size (against the square of the disc's area) and the p95 of the refined output, after 20 frames.
    """
    from sensing_cpu.glove_hsv import GloveMask

    rng = np.random.default_rng(100 + seed)
    template_px, size_px, out_px = [], [], []
    for k in range(frames):
        a = 2 * np.pi * k / 60
        gu, gv = 80 + 25 * np.cos(a), 60 + 25 * np.sin(a)
        mask = disc_mask(gu, gv, radius_px)
        if speckle:
            mask |= (rng.random(mask.shape) < speckle).astype(np.uint8)
        if random_sampling:
            ga.reset()
        match = ga.search(mask, GloveMask.integral(mask), (0, 0, mask.shape[1], mask.shape[0]))
        best = ga.pop[int(np.argmax(ga.fit))]
        if k >= 20:
            template_px.append(np.hypot(best[0] - gu, best[1] - gv))
            size_px.append(abs(best[2] - radius_px * np.sqrt(np.pi) / 2))
            out_px.append(np.hypot(match.u - gu, match.v - gv))
    return {"template_px": float(np.median(template_px)), "size_px": float(np.median(size_px)),
            "out_p95_px": float(np.percentile(out_px, 95))}
