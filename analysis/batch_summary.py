"""The batch's summary across sessions: summary.csv, a self-contained summary.html, JUnit XML.

Cells come from recordings (cycle, schedule, signal names, error messages) and are escaped
(`rigval.analysis.reports.escape`) like report.html.
"""

from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from rigval.analysis.reports.escape import html_href, html_text
from rigval.analysis.reports.junit_report import SessionResults, write_junit
from rigval.analysis.reports.tables import fmt

if TYPE_CHECKING:
    from rigval.analysis.batch import SessionOutcome

# Leading columns of the summary, in order; per-signal grade columns follow, then the rest.
LEAD_COLUMNS = (
    "session",
    "status",
    "cycle",
    "schedule",
    "distance_km",
    "range_km",
    "sim_range_km",
    "range_diff_pct",
    "range_energy_km",
    "rig_wh_per_km",
    "sim_wh_per_km",
    "energy_diff_pct",
    "rmsse_kmh",
)
TAIL_COLUMNS = ("failed_criteria", "error", "elapsed_s", "recording", "report_dir")

_CSS = """
body{font-family:system-ui,sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse;font-size:.85em} th,td{border:1px solid #ccc;padding:.25em .5em;white-space:nowrap}
th{background:#f3f3f3;text-align:left} td.num{text-align:right;font-variant-numeric:tabular-nums}
td.PASS{color:#1d6b1d;font-weight:700} td.FAIL{color:#a11;font-weight:700}
td.ERROR{color:#fff;background:#a11;font-weight:700}
.verdict{font-size:1.6em;font-weight:700}
"""


def summary_frame(sessions: list["SessionOutcome"]) -> pd.DataFrame:
    """One row per session, LEAD_COLUMNS first, grade.* next, TAIL_COLUMNS last."""
    frame = pd.DataFrame([s.row for s in sessions])
    grades = sorted(c for c in frame.columns if c.startswith("grade."))
    ordered = [c for c in LEAD_COLUMNS if c in frame] + grades
    ordered += [c for c in frame.columns if c not in ordered and c not in TAIL_COLUMNS]
    ordered += [c for c in TAIL_COLUMNS if c in frame]
    return frame[ordered]


def render_summary_html(frame: pd.DataFrame) -> str:
    """The summary table as one page; each session links to its report.html."""
    counts = frame["status"].value_counts().to_dict()
    overall = "PASS" if set(counts) <= {"PASS"} else "FAIL"
    head = "".join(f"<th>{html_text(c)}</th>" for c in frame.columns)
    rows = []
    for _, r in frame.iterrows():
        cells = []
        for col in frame.columns:
            value = r[col]
            text = html_text(fmt(None if pd.isna(value) else value))
            if col == "session" and r.get("status") != "ERROR":
                text = f'<a href="{html_href(r["report_dir"])}/report.html">{text}</a>'
            cls = value if col == "status" else ("num" if isinstance(value, int | float) else "")
            cells.append(f'<td class="{html_text(cls)}">{text}</td>')
        rows.append("<tr>" + "".join(cells) + "</tr>")
    tally = ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>rigval batch: {overall}</title><style>{_CSS}</style></head>
<body><div id="verdict" class="verdict">Batch: {overall}</div>
<p>{len(frame)} sessions: {html_text(tally)}</p>
<table id="summary"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}</tbody></table>
</body></html>
"""


def write_summary(
    sessions: list["SessionOutcome"], out_dir: Path, junit_path: str | Path | None = None
) -> dict[str, Path]:
    """Write summary.csv and summary.html (and JUnit, one testsuite per session); return paths."""
    frame = summary_frame(sessions)
    paths = {"csv": out_dir / "summary.csv", "html": out_dir / "summary.html"}
    frame.to_csv(paths["csv"], index=False)
    paths["html"].write_text(render_summary_html(frame), encoding="utf-8")
    if junit_path is not None:
        suites = [
            SessionResults(
                s.row["session"], s.results, s.error, float(s.row.get("elapsed_s") or 0.0)
            )
            for s in sessions
        ]
        paths["junit"] = write_junit(junit_path, suites)
    return paths
