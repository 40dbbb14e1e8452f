"""report.html in a real browser (Debian's chromium, headless, driven by playwright): it loads from a file
with the network blocked, logs no error, fetches nothing, fits 1280 px, and shows something."""

from __future__ import annotations

import shutil

import pytest
from helpers import ROOT, offline_page

from armcli.cli.app import invoke

CHROMIUM = shutil.which("chromium")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.browser,
    pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (make test installs it)"),
]
pytest.importorskip("playwright.sync_api", reason="playwright (a test extra) is not installed")


def test_the_report_page_in_chromium(tmp_path):
    out = tmp_path / "report"
    assert invoke(["report", str(ROOT / "studies" / "pilot"), "--out", str(out)]) == 0
    page_file = out / "report.html"
    with offline_page(page_file) as (page, errors, requests):
        shot = page.screenshot(full_page=False)
        widths = page.evaluate(
            "[document.documentElement.scrollWidth, document.querySelector('#summary table')"
            ".getBoundingClientRect().width]"
        )
        toc = page.eval_on_selector_all("nav a", "links => links.map(a => a.getAttribute('href'))")
        captions = page.eval_on_selector_all("figcaption", "c => c.map(x => x.textContent)")
        ticks = page.evaluate("document.body.innerText.includes('`')")
    assert errors == []
    assert requests == [page_file.as_uri()]
    assert max(widths) <= 1280
    assert {"#findings", "#summary", "#figures", "#conventions"} <= set(toc)
    assert len(captions) == 4 and all(len(c) > 40 for c in captions)
    assert not ticks  # no literal backticks: code is <code>
    from io import BytesIO

    from PIL import Image

    image = Image.open(BytesIO(shot)).convert("L")
    low, high = image.getextrema()
    assert high - low > 100  # not a blank page
