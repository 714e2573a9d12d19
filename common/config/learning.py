"""Config sections for the motion CPU's learning core: segmentation, FSNN, SOM, SSGA-2."""
from __future__ import annotations

from dataclasses import dataclass

from common.config import _fields as f


@dataclass
class FsnnConfig:
    """The fuzzy spiking neural network, eq. (1)-(4)."""

    grid: int = 5
    sigma_px: float = 24.0
    threshold: float = 0.7

    def __post_init__(self) -> None:
        s = "fsnn"
        f.number(s, "grid", self.grid, lo=2, hi=32, integer=True)
        f.number(s, "sigma_px", self.sigma_px, lo=0.0, lo_open=True)
        f.number(s, "threshold", self.threshold, lo=0.0, lo_open=True)


@dataclass
class SomConfig:
    """The self-organising map that clusters gestures."""

    nodes: int = 10

    def __post_init__(self) -> None:
        f.number("som", "nodes", self.nodes, lo=1, hi=1000, integer=True)


@dataclass
class Ssga2Config:
    """SSGA-2, the arm-trajectory GA, eq. (5)-(7)."""

    population: int = 200
    evaluations: int = 5000
    intermediate_points: int = 10
    eta: float = 0.05

    def __post_init__(self) -> None:
        s = "ssga2"
        f.number(s, "population", self.population, lo=4, hi=100000, integer=True)
        f.number(s, "evaluations", self.evaluations, lo=1, hi=10_000_000, integer=True)
        f.number(s, "intermediate_points", self.intermediate_points, lo=2, hi=1000, integer=True)
        f.number(s, "eta", self.eta, lo=0.0)
