"""Camera sources chosen by one string (``sim``, ``file:PATH``, ``device:N``) through a registry by kind."""
from __future__ import annotations

from sensing_cpu.sources.base import CameraSource, SourceContext, SourceError, open_source, register

# Importing the backends registers them.
from sensing_cpu.sources import sim as _sim  # noqa: F401,E402
from sensing_cpu.sources import video as _video  # noqa: F401,E402
from sensing_cpu.sources import mcap as _mcap  # noqa: F401,E402

__all__ = ["CameraSource", "SourceContext", "SourceError", "open_source", "register"]
