"""The report opens from disk in real headless Chromium: every figure loads, the page shows summary.json's numbers."""
from __future__ import annotations

import json

import pytest

from chromium_cdp import chromium_path, open_page

pytestmark = pytest.mark.slow

CHROMIUM = chromium_path()


def _numbers(summary: dict) -> list[str]:
    """The numbers a reader looks for: every trial's node, fitness and plan time, the timings, the session."""
    out = [str(summary["recording"]["duration_s"]), str(summary["recording"]["messages"])]
    for r in summary["trials"]:
        out += [str(r[k]) for k in ("node", "fitness", "plan_ms", "mean_error_mm") if r.get(k) is not None]
    out += [str(v) for v in summary["timings"].values() if v is not None]
    out += [r["learned_nodes"] for r in summary["recognition"]]
    return out


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium on this machine (.ci/run installs the system package)")
def test_report_opens_in_chromium_with_every_figure_and_number(first_demo):
    summary = first_demo.summary
    browser = open_page(first_demo.report / "index.html", CHROMIUM)
    try:
        images = browser.evaluate("JSON.stringify([...document.images].map(i => [i.getAttribute('src'), "
                                  "i.complete, i.naturalWidth]))")
        text = browser.evaluate("document.body.innerText")
    finally:
        browser.close()
    images = json.loads(images)
    assert [src for src, _, _ in images] == [f["file"] for f in summary["figures"]]
    assert all(done and width > 0 for _, done, width in images), images
    missing = [n for n in _numbers(summary) if n not in text]
    assert not missing, f"numbers of summary.json not on the page: {missing}"
