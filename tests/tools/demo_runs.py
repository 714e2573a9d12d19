"""Running ``hubot demo`` as a real process for the tests, and what a finished run left."""
from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from helpers import REPO, free_port, stack_flags

#: A circle and the gesture the arm once could not follow (its strokes at the person's tempo exceed the
#: joint limits at full size): the report's fidelity figures must show both reproduced.
GESTURES = ["circle_cw", "up_down"]


@dataclass
class DemoRun:
    """One finished ``hubot demo``: its output, report folder and data directory."""

    code: int
    output: str
    report: Path
    data_dir: Path

    @property
    def summary(self) -> dict:
        return json.loads((self.report / "summary.json").read_text())

    @property
    def recording(self) -> Path:
        return self.report / "session.mcap"


def run_demo(base: Path, name: str, mode: str, data_dir: Path, timeout_s: float = 240.0) -> DemoRun:
    report = base / name
    flags = stack_flags(free_port(), free_port(), data_dir)
    proc = subprocess.run([sys.executable, "-m", "hubot.cli", "demo", "--quick", "--plain", "--mode", mode,
                           "--gestures", ",".join(GESTURES), "--seed", "3", "--out", str(report), *flags],
                          capture_output=True, text=True, timeout=timeout_s, cwd=REPO, stdin=subprocess.DEVNULL)
    return DemoRun(proc.returncode, proc.stdout + proc.stderr, report, data_dir)
