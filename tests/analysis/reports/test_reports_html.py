"""report.html: self-contained, verdict first, SVG figures inline; rendered in headless Chromium."""

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from rigval.analysis.reports.panels import PANELS

from .svg_read import parse

CHROMIUM = (
    shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _chromium(*args: str, timeout_s: float = 120) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory() as profile:
        cmd = [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={profile}",
            *args,
        ]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)


def test_html_is_self_contained_and_opens_with_the_verdict(written):
    _, outcome, _ = written
    page = outcome.paths["html"].read_text()
    body = page[page.index("<body>") + len("<body>") :]
    assert body.lstrip().startswith(f'<div id="verdict" class="verdict {outcome.verdict}">')
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//)""", page)
    assert "<script" not in page and "<link" not in page and "@import" not in page
    assert "data:image" not in page and "<img" not in page
    figures = re.findall(r'<figure id="plot-([^"]+)" aria-label="([^"]*)">(<svg .*?</svg>)'
                         r"</figure>", page)
    assert len(figures) == page.count("<figure") == page.count("<svg ") == 9  # 8 panels + map
    titles = {p.path.replace("/", "-"): p.title for p in PANELS}
    for plot_id, caption, svg in figures:
        root = parse(svg)  # each figure is well-formed SVG on its own
        shown = root.find("{http://www.w3.org/2000/svg}title").text
        assert root.get("role") == "img" and shown == titles.get(plot_id, shown) == caption
    assert page.index('id="criteria"') < page.index('id="signals"') < page.index("<figure")
    for r in outcome.results:
        assert r.criterion.name in page


@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (apt-get install chromium)")
def test_chromium_renders_verdict_and_plots(written, tmp_path):
    _, outcome, _ = written
    page = outcome.paths["html"].read_text()
    # a probe (only in this copy) writes what the browser decoded into the DOM
    probe = (
        "<script>window.onload=()=>{const i=[...document.querySelectorAll('figure svg')];"
        "document.body.dataset.probe=i.length+':'+i.filter(x=>x.getBoundingClientRect().width"
        ">300&&x.querySelector('path.line,path.step,g.density')).length+':'+"
        "getComputedStyle(document.getElementById('verdict')).color;}</script></body>"
    )
    probed = tmp_path / "probed.html"
    probed.write_text(page.replace("</body>", probe))
    proc = _chromium("--virtual-time-budget=10000", "--dump-dom", probed.as_uri())
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = proc.stdout
    m = re.search(r'data-probe="(\d+):(\d+):([^"]+)"', dom)
    assert m, dom[:500]
    assert m.group(1) == m.group(2) == "9"  # every plot laid out at a real size, with data
    color = {"FAIL": "rgb(170, 17, 17)", "PASS": "rgb(29, 107, 29)"}[outcome.verdict]
    assert m.group(3) == color
    assert f">{outcome.verdict}</div>" in dom
    shot = tmp_path / "shot.png"
    proc = _chromium(
        "--window-size=1200,2400", f"--screenshot={shot}", outcome.paths["html"].as_uri()
    )
    assert proc.returncode == 0 and shot.read_bytes().startswith(PNG_MAGIC)
    assert Path(shot).stat().st_size > 50_000  # tables and plots, not a blank page
