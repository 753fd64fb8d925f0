"""The report leads with the headline (issue 23, item 11): Fig. 8's metrics over the preset's window t ≥ 3 s
with units and the SOFNN-SMC / SMC ratio (~1/50), and every chart drawn anew as SVG at a readable size."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import pytest

from .conftest import ARTIFACTS
from .test_teach import open_finished

pytestmark = pytest.mark.browser


def _tables(html: str) -> list[list[list[str]]]:
    """Every table of the report as rows of cell texts (header row first)."""
    out = []
    for table in re.findall(r"<table>.*?</table>", html, flags=re.S):
        rows = re.findall(r"<tr>(.*?)</tr>", table, flags=re.S)
        out.append(
            [[re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", r, re.S)] for r in rows]
        )
    return out


def test_fig8_report_leads_with_the_windowed_headline_and_readable_charts(page, live_server):
    open_finished(page, live_server, "fig8_figure_eight")
    page.click("#sidebar [data-tab='runs']")
    with page.expect_download(timeout=60_000) as dl:
        page.click("#btn-report")
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / "report_fig8.html"
    dl.value.save_as(path)
    html = path.read_text()
    first_h2 = re.search(r"<h2[^>]*>(.*?)</h2>", html).group(1)
    assert first_h2.startswith("Headline: metrics over t ∈ [3, 25.13] s"), first_h2
    assert "after the start transient" in first_h2
    head, *rows = _tables(html)[0]
    assert head == ["metric", "SMC", "SOFNN-SMC", "SOFNN-SMC / SMC"]
    rms = next(r for r in rows if r[0].startswith("RMS e_p"))
    assert re.fullmatch(r"RMS e_p \[(mm|µm)\]", rms[0]), rms
    ratio = re.fullmatch(r"1/(\d+(?:\.\d+)?)", rms[3])
    assert ratio and 30 <= float(ratio.group(1)) <= 80, f"Fig. 8's ~1/50 over t ≥ 3 s: {rms}"
    assert all(re.search(r"\[.+\]$", r[0]) for r in rows), "every row names its unit"
    # the whole run's table follows, with units too, and shows why it is not the headline (ratio near 1)
    whole = _tables(html)[1]
    assert whole[0][-1] == "SOFNN-SMC / SMC" and any(r[0].startswith("RMS e_p [") for r in whole[1:])
    # every chart drawn anew at the report's sizes: time charts 900 × 300, the XY paths 640 × 480
    svgs = re.findall(r"<svg[^>]*>.*?</svg>", html, flags=re.S)
    assert len(svgs) >= 6 and "<img" not in html
    sizes = []
    for text in svgs:
        root = ET.fromstring(text)
        sizes.append((int(root.get("width")), int(root.get("height"))))
        assert any(e.tag.endswith("polyline") for e in root.iter()), "a drawn series"
    assert sizes[0] == (640, 480) and all(s == (900, 300) for s in sizes[1:]), sizes
    ticks = {e.text for e in ET.fromstring(svgs[1]).iter() if e.tag.endswith("text")}
    assert {"5", "10", "15", "20", "25"} <= ticks, f"a time chart spans the window t ∈ [3, 25.13] s: {ticks}"
    ids = re.findall(r'<clipPath id="([^"]+)"', html)
    assert len(ids) == len(set(ids)) == len(svgs), "each chart clips to its own plot box"
    # opened as a page: no request leaves the file, the headline is what a reader sees first
    report = page.context.new_page()
    requests = []
    report.on("request", lambda r: requests.append(r.url) if not r.url.startswith(("file:", "data:")) else None)
    report.goto(path.as_uri())
    assert report.locator("h2").first.inner_text().startswith("Headline")
    report.set_viewport_size({"width": 1366, "height": 768})
    report.screenshot(path=str(ARTIFACTS / "report_fig8_1366x768.png"))
    report.locator("svg").nth(1).screenshot(path=str(ARTIFACTS / "report_fig8_errors_chart.png"))
    assert requests == []
    report.close()
    assert page.omr_log.console_errors == []
