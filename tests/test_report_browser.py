"""The report opens in a real browser: every figure loads, the claims table is there.

Headless Debian Chromium (``/usr/bin/chromium``) driven by Playwright; no browser is
downloaded. Skips only when no Chromium binary exists.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from flexslew.claims import CLAIMS
from flexslew.scenario import PAPER_CASES

from test_reproduce import reproduced

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


def _chromium():
    for c in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser")):
        if c and Path(c).exists():
            return c
    return None


pytestmark = pytest.mark.browser


def test_report_in_headless_chromium(tmp_path_factory):
    exe = _chromium()
    if exe is None:
        pytest.skip("no chromium binary (apt-get install chromium); .ci/run installs it")
    from playwright.sync_api import sync_playwright

    report = reproduced(tmp_path_factory) / "report.html"
    requests = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.on("request", lambda r: requests.append(r.url))
            page.goto(report.as_uri(), wait_until="load")
            imgs = page.evaluate(
                "() => Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth])")
            rows = page.evaluate(
                "() => document.querySelectorAll('table.claims tbody tr').length")
            # the metrics table fits the page at 1400 px (issue 12: it overflowed)
            fit = page.evaluate(
                "() => { const t = document.querySelector('table.metrics');"
                " return [t.getBoundingClientRect().right,"
                " document.body.getBoundingClientRect().right]; }")
            header = page.evaluate(
                "() => Array.from(document.querySelectorAll('table.claims th'))"
                ".map(t => t.textContent)")
        finally:
            browser.close()
    # truth: a decoded PNG has a positive natural width; a broken image has 0
    assert fit[0] <= fit[1] + 0.5, fit      # table's right edge within the body's (px)
    assert len(imgs) == len(PAPER_CASES) + 1 + 4   # cases, rigid variant, 4 overlays
    assert all(complete and width > 0 for _, complete, width in imgs), imgs
    assert rows == len(CLAIMS)
    assert {"what the paper reports", "what we get", "holds?"} <= set(header)
    # self-contained: the only request is the file itself (figures are data URIs)
    assert all(u.startswith(("file:", "data:")) for u in requests), requests
