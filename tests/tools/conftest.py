"""Real demo runs shared by the report, browser and replay tests (each run is a minute of real processes)."""
from __future__ import annotations

import pytest

from demo_runs import DemoRun, run_demo


@pytest.fixture(scope="session")
def first_demo(tmp_path_factory) -> DemoRun:
    """A quick demo in imitation on a fresh knowledge base: it learns both gestures."""
    base = tmp_path_factory.mktemp("demo")
    run = run_demo(base, "first", "imitation", base / "data")
    assert run.code == 0, run.output[-4000:]
    return run


@pytest.fixture(scope="session")
def second_demo(first_demo) -> DemoRun:
    """A second quick demo, in interaction, on the knowledge base the first one left."""
    run = run_demo(first_demo.report.parent, "second", "interaction", first_demo.data_dir)
    assert run.code == 0, run.output[-4000:]
    return run
