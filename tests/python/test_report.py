"""The HTML report in real headless Chromium: no console errors, every
image decoded, and the table's figures equal to the statistics JSON."""

import html.parser
import json
import re
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PELT = Path(os.environ.get("PELT", ROOT / "target" / "release" / "pelt"))
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module", params=["sphere", "snow", "mesh-shadows"])
def report(request, tmp_path_factory):
    # snow: hair and motion-blurred particles, whose section and checks the
    # report adds; mesh-shadows: two lights casting shadows, whose opacity
    # maps the report shows.
    d = tmp_path_factory.mktemp("report")
    subprocess.run(
        [str(PELT), "render", str(ROOT / "scenes" / f"{request.param}.toml"), "-o", str(d / "r.exr"),
         "--renormalize", "5", "--report", str(d / "report"), "--quiet"],
        check=True,
    )
    return d / "report"


def chromium(page, profile):
    if not CHROMIUM:
        # CI installs it (scripts/test, as root): there a missing browser fails.
        assert not os.environ.get("CI"), "Debian's chromium is needed: scripts/test installs it"
        pytest.skip("Debian's chromium is missing (apt-get install chromium)")
    out = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
         "--virtual-time-budget=10000", "--dump-dom", page.as_uri()],
        capture_output=True, text=True, timeout=120,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout, out.stderr


class Cells(html.parser.HTMLParser):
    """Collects <td|span data-key=... data-value=...>text</td|span> and the body's attributes."""

    def __init__(self):
        super().__init__()
        self.cells, self.body, self._key = {}, {}, None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "body":
            self.body = a
        if tag in ("td", "span") and "data-key" in a:
            self._key = (a["data-key"], float(a["data-value"]))
            self.cells[self._key[0]] = [self._key[1], ""]

    def handle_data(self, data):
        if self._key:
            self.cells[self._key[0]][1] += data

    def handle_endtag(self, tag):
        if tag in ("td", "span"):
            self._key = None


def scene_text(report):
    """The scene file the report was rendered from (its command names it)."""
    cmd = (report / "index.html").read_text().split('<code id="command">')[1].split("</code>")[0]
    return Path(next(w for w in cmd.split() if w.endswith(".toml"))).read_text()


def lookup(stats, key):
    if key.startswith("assumption."):
        name = key.split(".", 1)[1]
        return next(c["value"] for c in stats["assumptions"] if c["name"] == name)
    v = stats
    for part in key.split("."):
        v = v[part]
    return v


def test_report_loads_cleanly_in_chromium(report, tmp_path):
    page = report / "index.html"
    text = page.read_text()
    assert "http://" not in text.replace("http://www.w3.org", "") and "https://" not in text, "the page must not reach the network"
    dom, log = chromium(page, tmp_path / "profile")
    console = [l for l in log.splitlines() if "CONSOLE" in l]
    assert not [l for l in console if "rror" in l or "Uncaught" in l], console
    p = Cells()
    p.feed(dom)
    loaded, total = map(int, p.body["data-images"].split("/"))
    assert total >= 7 and loaded == total, p.body

    stats = json.loads((report / "stats.json").read_text())
    assert len(p.cells) >= 8 + 4
    for key, (value, shown) in p.cells.items():
        expect = lookup(stats, key)
        assert value == pytest.approx(expect, rel=1e-12, abs=1e-300), key
        # The shown text is the same number, rounded for display.
        digits = len(shown.split(".")[1]) if "." in shown else 0
        assert abs(float(shown) - expect) <= 0.5 * 10 ** -digits + 1e-12, (key, shown, expect)
    names = {c["name"] for c in stats["assumptions"]}
    expected = {"homogeneity", "independence", "depth order", "ensemble"}
    if stats["particles"] > 0:
        expected |= {"particle homogeneity", "particle ensemble"}
        assert "particle_dalpha.mean" in p.cells and total >= 8
    assert names == expected
    # Each light that casts shadows shows its opacity map, twice.
    shadowed = len(re.findall(r"^shadows = true", scene_text(report), re.M))
    maps = dom.count("opacity map, all layers")
    assert maps == shadowed and dom.count("opacity map, first quarter") == shadowed, (maps, shadowed)
    assert total >= 7 + 2 * shadowed
