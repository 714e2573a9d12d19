"""Where benchmark results go, and writing them."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

RESULTS_DIR = Path(__file__).resolve().parent / "results"


def _finite_or_null(x: Any) -> Any:
    """JSON has no NaN: write it as null (numpy scalars become plain numbers)."""
    value = float(x)
    return value if math.isfinite(value) else None


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON, creating the folder; say where."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, default=_finite_or_null), encoding="utf-8")
    print(f"\nwrote {path}")
    return path


def percentile(values: list[float], q: float) -> float:
    """The nearest-rank ``q`` quantile (0..1) of ``values``."""
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]
