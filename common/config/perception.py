"""Config sections for the sensing CPU: camera source, human search, glove tracking (SSGA-1)."""
from __future__ import annotations

from dataclasses import dataclass

from common.config import _fields as f


@dataclass
class SensingConfig:
    """Which camera the sensing process reads and how it publishes."""

    #: ``sim`` (frames from Zenoh), ``file:PATH`` (a video file), ``device:N`` (V4L2 camera).
    camera: str = "sim"
    #: For ``file:`` sources: play at the file's own frame rate (true) or as fast as possible.
    realtime: bool = True
    #: Publish debug overlay frames on hubot/sensing/debug.
    debug_overlay: bool = False

    def __post_init__(self) -> None:
        s = "sensing"
        f.text(s, "camera", self.camera)
        kind = self.camera.partition(":")[0]
        if kind not in ("sim", "file", "device") or (kind != "sim" and ":" not in self.camera):
            f.fail(s, "camera", self.camera, "must be 'sim', 'file:PATH' or 'device:N'")
        if kind == "device" and not self.camera.partition(":")[2].isdigit():
            f.fail(s, "camera", self.camera, "device:N needs a camera number, e.g. device:0")
        f.bool_(s, "realtime", self.realtime)
        f.bool_(s, "debug_overlay", self.debug_overlay)


@dataclass
class Ssga1Config:
    """SSGA-1, the glove template-matching GA (paper section 2.1)."""

    population: int = 120
    evaluations_per_frame: int = 300
    seed: int = 0

    def __post_init__(self) -> None:
        s = "ssga1"
        f.number(s, "population", self.population, lo=4, hi=10000, integer=True)
        f.number(s, "evaluations_per_frame", self.evaluations_per_frame, lo=1, hi=100000, integer=True)
        f.number(s, "seed", self.seed, lo=0, integer=True)
