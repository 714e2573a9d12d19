"""Config section for the head camera's lens, read by every process that needs it (``common/camera.py``)."""
from __future__ import annotations

from dataclasses import dataclass

from common.config import _fields as f


@dataclass
class CameraConfig:
    """The head camera: its field of view, the same for sensing, the head servo, the search and the sim."""

    #: Horizontal field of view (deg), edge to edge of the image; the paper's CCD sees -30..30 deg.
    #: The image size comes from each frame (sensing), ``sim.camera_width``/``height`` (the sim) and
    #: ``segmentation.image_width_px``/``height_px`` (the head servo).
    hfov_deg: float = 60.0

    def __post_init__(self) -> None:
        f.number("camera", "hfov_deg", self.hfov_deg, lo=10.0, hi=170.0)
