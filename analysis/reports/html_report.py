"""report.html: one self-contained page (inline CSS, inline SVG figures, no script, no network).

It opens with the verdict, then the acceptance criteria, the metric tables and the plots.
Every value is escaped (`escape.html_text`): names and metadata from files are text, never markup.
"""

from typing import Any

from . import tables
from .criteria import CriterionResult, verdict_text
from .escape import html_text
from .markdown_report import session_name, vehicle_line
from .panels import PANELS, TRENDS

# The inline SVG figures' frame, shared with summary.html (batch_summary).
FIGURE_CSS = """figure{margin:1em 0} figure svg{display:block;max-width:100%;height:auto;
border:1px solid #eee}
"""
_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:0 auto;max-width:1100px;
     padding:1.5em;color:#222;line-height:1.4}
h1{font-size:1.5em;margin:.2em 0} h2{font-size:1.15em;margin-top:1.6em;border-bottom:1px solid #ddd}
.verdict{font-size:2em;font-weight:700;padding:.4em .8em;border-radius:6px;display:inline-block}
.verdict.PASS{background:#e3f4e3;color:#1d6b1d;border:2px solid #1d6b1d}
.verdict.FAIL{background:#fbe4e4;color:#a11;border:2px solid #a11}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em} .scroll{overflow-x:auto}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:left}
th{background:#f3f3f3} td.num{text-align:right;font-variant-numeric:tabular-nums}
td.PASS{color:#1d6b1d;font-weight:700} td.FAIL{color:#a11;font-weight:700} td.SKIP{color:#777} td.NOT_APPLICABLE{color:#777}
.meta{color:#555} .warn{color:#8a5a00}
""" + FIGURE_CSS


def html_table(table: tables.Table, css_id: str, status_col: int | None = None) -> str:
    """A Table as an escaped HTML table (id `css_id`); `status_col` cells get their value as class."""
    header, rows = table
    if not rows:
        return "<p>None.</p>"
    head = "".join(f"<th>{html_text(h)}</th>" for h in header)
    body = []
    for row in rows:
        cells = []
        for i, cell in enumerate(row):
            cls = cell if i == status_col else ("num" if _numeric(cell) else "")
            cells.append(f'<td class="{html_text(cls)}">{html_text(cell)}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    table = (
        f'<table id="{css_id}"><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table>'
    )
    return f'<div class="scroll">{table}</div>'


def _numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def html_figure(plot_id: str, svg: str, caption: str) -> str:
    """An inline <svg> (plots.py, svg_chart) as a <figure> whose accessible name is the
    caption (the figure shows its own title): the page stays self-contained, no image files."""
    return (f'<figure id="plot-{html_text(plot_id.replace("/", "-"))}" '
            f'aria-label="{html_text(caption)}">{svg}</figure>')


def render_html(
    report: dict[str, Any], results: list[CriterionResult], verdict: str,
    figures: dict[str, str], trend_figures: dict[str, str]) -> str:
    """The page as a string; `figures` maps plot ids (panel paths, 'operating_points') to SVG
    text, `trend_figures` trend ids to SVG text (plots.report_figures draws both)."""
    name = html_text(session_name(report))
    failed = [r.criterion.name for r in results if r.status == "FAIL"]
    n_pass = sum(r.status == "PASS" for r in results)
    summary = f"{n_pass} of {len(results)} criteria passed"
    if failed:
        summary += "; failed: " + ", ".join(html_text(f) for f in failed)
    titles = {p.path: p.title for p in PANELS} | {
        "operating_points": "Motor operating points over the efficiency map"
    }
    plots = "".join(html_figure(pid, svg, titles.get(pid, pid)) for pid, svg in figures.items())
    trend_titles = {t.path: t.title for t in TRENDS}
    trends = "".join(html_figure(pid, svg, trend_titles[pid])
                     for pid, svg in trend_figures.items())
    warnings = report.get("warnings") or []
    warn_html = (
        "<h2>Warnings</h2><ul>"
        + "".join(f'<li class="warn">{html_text(w)}</li>' for w in warnings)
        + "</ul>"
        if warnings
        else ""
    )
    meta = " · ".join(html_text(x) for x in (report.get("cycle"), report.get("schedule"),
                                              vehicle_line(report)) if x)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>rigval report: {name} - {verdict}</title><style>{_CSS}</style></head>
<body>
<div id="verdict" class="verdict {verdict}">{verdict}</div>
<p id="verdict-text">{html_text(verdict_text(results))}</p>
<h1>rigval report: {name}</h1>
<p class="meta">{meta}{" · " if meta else ""}{summary}</p>
<h2>Acceptance criteria</h2>{html_table(tables.criteria_table(results), "criteria", status_col=4)}
<h2>Range and energy</h2>{html_table(tables.summary_table(report), "summary")}
{html_table(tables.energy_table(report), "energy")}
<h2>Rig vs simulation, per signal</h2>
<p>Errors are simulation - rig in the signal's unit; Z, EP, EM, ES, R and the grade are ISO/TS 18571
scores with the rig as the measurement and the simulation as the comparison.</p>
{html_table(tables.signals_table(report), "signals")}
<h2>Drive quality (SAE J2951)</h2>{html_table(tables.j2951_table(report), "j2951")}
<h2>Speed-tolerance violations (40 CFR 600.109)</h2>{html_table(tables.violations_table(report), "violations")}
<h2>Shifts</h2>{html_table(tables.shifts_table(report), "shifts")}
<h2>Cycle repetitions</h2>{html_table(tables.repetitions_table(report), "repetitions")}
<details><summary>phases</summary>{html_table(tables.phases_table(report), "phases")}</details>
{trends}
{warn_html}
<h2>Plots</h2>
{plots}
<h2>Session</h2>
<details><summary>{len(tables.metadata_table(report)[1])} metadata fields</summary>
{html_table(tables.metadata_table(report), "metadata")}</details>
<h2>Signal sources</h2>{html_table(tables.signal_sources_table(report), "signal-sources")}
</body></html>
"""
