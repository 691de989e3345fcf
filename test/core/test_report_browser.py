"""The HTML report in a real browser: headless Chromium loads the report of two short offline runs.

Checked over the DevTools protocol (``chromium_cdp``) in a 1280 x 800 viewport: every figure
decodes (``img.decode()`` resolves) with a non-zero natural size and spans >= 90 % of the
content width; the summary, the identity table and the path figure lie wholly in the first
screen and nothing is wider than the viewport; the summary's values carry units; the first
screen shows no metric key and no raw SI float (a number with three or more decimals, as
0.01915 m would be); the page loads nothing
from the network and logs no console error, exception or failed load. Skipped only when no
Chromium is installed (scripts/test.sh installs Debian's ``chromium`` when run as root).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest
from chromium_cdp import PageResult, find_chromium, load_page

from ductbot_bringup.bags.reader import load_run
from ductbot_bringup.cli import simulate
from ductbot_bringup.reports.report import write_report
from ductbot_bringup.reports.summary import HEADLINES

pytestmark = pytest.mark.skipif(
    find_chromium() is None,
    reason="chromium not installed (apt-get install chromium; scripts/test.sh does it as root)")

WIDTH, HEIGHT = 1280, 800
PROBE = r"""
(async () => {
  const box = el => { const r = el.getBoundingClientRect();
                      return {top: r.top, bottom: r.bottom, width: r.width}; };
  const main = document.querySelector("main"), style = getComputedStyle(main);
  const content = main.clientWidth - parseFloat(style.paddingLeft)
                  - parseFloat(style.paddingRight);
  const images = [...document.images];
  const decoded = await Promise.all(images.map(i => i.decode().then(() => true, () => false)));
  const firstScreen = [];
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  for (let node = walker.nextNode(); node; node = walker.nextNode()) {
    const range = document.createRange(); range.selectNodeContents(node);
    const r = range.getBoundingClientRect();
    if (r.height > 0 && r.top < innerHeight && r.bottom > 0) firstScreen.push(node.textContent);
  }
  return {
    content,
    images: images.map((i, k) => ({alt: i.alt, decoded: decoded[k], natural: [i.naturalWidth,
                                   i.naturalHeight], ...box(i)})),
    summary: box(document.getElementById("summary")),
    identity: box(document.getElementById("identity")),
    cells: [...document.querySelectorAll("#summary tr")].slice(1)
             .map(tr => [...tr.cells].map(c => c.innerText.trim())),
    firstScreen: firstScreen.join(" "),
    scrollWidth: document.documentElement.scrollWidth,
    resources: performance.getEntriesByType("resource").map(e => e.name),
  };
})()
"""
# value cells: a number with a unit (and a mark), a change, or a word
VALUE = re.compile(r"^((<= )?[+-]?\d+(\.\d+)? (mm|mm/s|deg|s|%)"
                   r"|yes|no|never|same|differs|not recorded|no samples|-)( ✓| ✗ FAIL)?$")
RAW_FLOAT = re.compile(r"\d\.\d{3,}")


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory) -> tuple[PageResult, Path]:
    root = tmp_path_factory.mktemp("browser")
    args = argparse.Namespace(scenarios=["default", "paper_backstepping_40n"],
                              overrides=["duration_s=12"], grid=[], out=root / "sim",
                              transient_s=10.0, settle_band_m=0.005)
    assert simulate.run(args) == 0
    sources = [root / "sim" / "default", root / "sim" / "paper_backstepping_40n"]
    report = write_report([load_run(p) for p in sources], root / "report", "html",
                          sources=sources)
    result = load_page(report.resolve().as_uri(), WIDTH, HEIGHT, PROBE)
    (root / "first_screen.png").write_bytes(result.screenshot_png)
    return result, root


def test_every_figure_decodes_full_width(page: tuple[PageResult, Path]) -> None:
    result = page[0]
    value = result.value
    assert {i["alt"] for i in value["images"]} == {
        "path", "tracking_errors", "velocity_errors", "torques", "brush", "slip_icr"}
    for image in value["images"]:
        assert image["decoded"], image["alt"]
        assert min(image["natural"]) > 0, image
        assert image["width"] >= 0.9 * value["content"], image


def test_first_screen_shows_summary_identity_and_path(page: tuple[PageResult, Path]) -> None:
    value = page[0].value
    path = next(i for i in value["images"] if i["alt"] == "path")
    for name, item in (("summary", value["summary"]), ("identity", value["identity"]),
                       ("path figure", path)):
        assert 0 <= item["top"] and item["bottom"] <= HEIGHT, (name, item)
    assert value["scrollWidth"] <= WIDTH  # no horizontal scrolling
    assert (page[1] / "first_screen.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_summary_in_engineering_units_and_no_raw_si(page: tuple[PageResult, Path]) -> None:
    value = page[0].value
    labels = [row[0] for row in value["cells"]]
    assert labels == [h.label for h in HEADLINES]
    for row in value["cells"]:
        for cell in row[1:]:
            assert VALUE.match(cell), (row[0], cell)
    assert any(" mm" in cell for row in value["cells"] for cell in row[2:])
    text = value["firstScreen"]
    assert not RAW_FLOAT.search(text), RAW_FLOAT.findall(text)
    for h in HEADLINES:
        assert h.unit == "" or h.key not in text  # 'unstable' is a word, 'rms_e_y_m' a key
    assert "t = 0 is" in text  # the time axis is defined on the first screen


def test_no_console_errors_and_no_network(page: tuple[PageResult, Path]) -> None:
    result = page[0]
    assert result.errors == []
    remote = [u for u in result.value["resources"]
              if not u.startswith(("data:", "file:"))]
    assert remote == []
