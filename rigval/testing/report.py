"""report.html and report.rrd of one comparison: per signal its limits and verdicts, the
failures, and actual vs reference over time (inline SVG plots; Rerun lines)."""

import uuid
from pathlib import Path

import numpy as np
import rerun as rr

from rigval.analysis.reports.escape import html_text, markdown_text
from rigval.analysis.reports.html_report import FIGURE_CSS, html_figure, html_table
from rigval.analysis.reports.rrd_report import send_series
from rigval.analysis.reports.svg_chart import Chart, hex_color

ACTUAL_RGB, REFERENCE_RGB = (214, 39, 40), (31, 119, 180)


def _rows(comparison) -> list[list[str]]:
    rows = []
    for result in comparison.results.values():
        failed = {f.metric: f for f in result.failures}
        figures = ", ".join(f"{k} {v:.6g}" if isinstance(v, float) else f"{k} {v}"
                            for k, v in result.figures.items() if v is not None)
        metrics = [f.metric for f in result.failures] or ["all"]
        for metric in metrics:
            f = failed.get(metric)
            rows.append([result.name, metric, f.limit if f else "", f.measured if f else figures,
                         "FAIL" if f else "PASS"])
    return rows


def _plot(result) -> str | None:
    """Reference and actual over time as SVG, a red line at each failure's worst time."""
    if result.time_s.size == 0:
        return None
    chart = Chart(1000, 260, result.name, "time since the reference's start (s)", result.name)
    t = np.asarray(result.time_s, dtype=np.float64)
    chart.line(t, result.reference, hex_color(REFERENCE_RGB), "reference", width_px=1.2)
    chart.line(t, result.actual, hex_color(ACTUAL_RGB), "actual", width_px=1.2, dash="--")
    if chart.empty:
        return None
    worst = [f.worst_time_s for f in result.failures if f.worst_time_s is not None]
    if worst:
        chart.vlines(worst, "#a11", "worst deviation")
    return chart.svg(pad=(0.0, 0.05))


def _html(comparison) -> str:
    verdict = "PASS" if comparison.passed else "FAIL"
    table = html_table((["signal", "metric", "limit", "measured", "status"], _rows(comparison)),
                       "signals", status_col=4)
    failures = "".join(f"<li><pre>{html_text(f.line())}</pre></li>" for f in comparison.failures)
    notes = "".join(f'<li class="warn">{html_text(n)}</li>' for n in comparison.notes)
    figures = "".join(html_figure(name, svg, name) for name, r in comparison.results.items()
                      if (svg := _plot(r)) is not None)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>rigval comparison - {verdict}</title>
<style>body{{font-family:system-ui,sans-serif;max-width:1100px;margin:auto;padding:1em}}
td,th{{border:1px solid #ccc;padding:.2em .5em}} table{{border-collapse:collapse}}
td.PASS{{color:#1d6b1d;font-weight:700}} td.FAIL{{color:#a11;font-weight:700}}
.warn{{color:#8a5a00}} {FIGURE_CSS}</style></head><body>
<h1 id="verdict">{verdict}: actual vs {html_text(comparison.reference_label)}</h1>
{table}<h2>Failures</h2><ul>{failures or "<li>None.</li>"}</ul><ul>{notes}</ul>
<h2>Signals</h2>{figures}</body></html>
"""


def _rrd(comparison, path: Path) -> None:
    rec = rr.RecordingStream("rigval_comparison", recording_id=str(uuid.uuid4()),
                             send_properties=False)
    rec.save(path)
    for name, r in comparison.results.items():
        if r.time_s.size:
            send_series(rec, f"{name}/reference", r.time_s, r.reference.astype(float),
                        "reference", REFERENCE_RGB)
            send_series(rec, f"{name}/actual", r.time_s, r.actual.astype(float), "actual",
                        ACTUAL_RGB)
    text = "\n\n".join(markdown_text(line) for line in comparison.message().splitlines())
    rec.log("comparison", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
    rec.flush()
    rec.disconnect()


def write_comparison_report(comparison, out_dir: Path) -> dict[str, Path]:
    """Write report.html and report.rrd into `out_dir`; their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"html": out_dir / "report.html", "rrd": out_dir / "report.rrd"}
    paths["html"].write_text(_html(comparison), encoding="utf-8")
    _rrd(comparison, paths["rrd"])
    return paths
