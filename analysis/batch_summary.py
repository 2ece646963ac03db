"""The batch's summary across sessions: summary.csv, summary.json, a self-contained
summary.html, summary.md, summary.rrd and JUnit XML.

The campaign tables (groups, the paper's comparison, trends, outliers) come from
`rigval.analysis.campaign_stats`. Cells come from recordings (cycle, schedule, signal names,
metadata, error messages) and are escaped (`rigval.analysis.reports.escape`) like report.html.
"""

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

import rigval
from rigval.analysis.campaign_stats import DEFAULT_GROUP_BY, Campaign, analyse_campaign
from rigval.analysis.pipeline import json_safe
from rigval.analysis.reports import campaign_tables as ct
from rigval.analysis.reports.criteria import CriterionResult
from rigval.analysis.reports.escape import html_href, html_text, markdown_text
from rigval.analysis.reports.html_report import FIGURE_CSS, html_figure, html_table
from rigval.analysis.reports.junit_report import SessionResults, write_junit
from rigval.analysis.reports.markdown_report import md_table
from rigval.analysis.reports.tables import fmt

SUMMARY_SCHEMA_VERSION = 1


@dataclass
class SessionOutcome:
    """One recording's summary row, its criteria results, its error if it failed, its
    session metadata, and whether its catalogued reports were reused instead of analysed."""

    row: dict[str, Any]
    results: list[CriterionResult] = field(default_factory=list)
    error: str | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    reused: bool = False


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
.verdict{font-size:1.6em;font-weight:700} h2{font-size:1.15em;margin-top:1.6em}
.warn{color:#8a5a00}
""" + FIGURE_CSS


def summary_frame(sessions: list[SessionOutcome]) -> pd.DataFrame:
    """One row per session, LEAD_COLUMNS first, grade.* next, TAIL_COLUMNS last."""
    frame = pd.DataFrame([s.row for s in sessions])
    grades = sorted(c for c in frame.columns if c.startswith("grade."))
    ordered = [c for c in LEAD_COLUMNS if c in frame] + grades
    ordered += [c for c in frame.columns if c not in ordered and c not in TAIL_COLUMNS]
    ordered += [c for c in TAIL_COLUMNS if c in frame]
    return frame[ordered]


def render_summary_html(
    frame: pd.DataFrame, campaign: Campaign, figures: dict[str, tuple[str, str]]
) -> str:
    """The summary table as one page, each session linking to its report.html; then the
    campaign's comparison, groups, outliers, trends and figures ({id: (SVG, caption)})."""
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
{_campaign_html(campaign, figures)}
</body></html>
"""


def _campaign_html(campaign: Campaign, figures: dict[str, tuple[str, str]]) -> str:
    by = campaign.by
    plots = "".join(html_figure(pid, svg, caption) for pid, (svg, caption) in figures.items())
    warnings = "".join(f'<p class="warn">{html_text(w)}</p>' for w in campaign.warnings)
    return f"""{warnings}
<h2>Range gain over the dynamic schedule (the paper's comparison)</h2>
<p>Mean of the repeats; 95 % interval of the difference of means (Welch-Satterthwaite) in % of
the dynamic schedule's mean; p: Welch's t-test. Paper: its simulated Table 2.</p>
{html_table(ct.comparison_table(campaign.comparison), "comparison")}
<h3>Every schedule over every other</h3>
{html_table(ct.pairwise_table(campaign.groups, by), "pairwise")}
<h2>Groups by {html_text(", ".join(by))}</h2>
{html_table(ct.groups_table(campaign.groups, by), "groups")}
<h2>Outliers (robust z &gt; 3.5 within the group)</h2>
{html_table(ct.outliers_table(campaign.outliers, by), "outliers")}
<h2>Trends over the sessions (start-time order)</h2>
{html_table(ct.trends_table(campaign.trends, by), "trends")}
<h2>Plots</h2>
{plots}"""


def render_summary_markdown(campaign: Campaign, counts: dict[str, int]) -> str:
    """summary.md: the tally, the paper's comparison, the groups and the outliers."""
    tally = ", ".join(f"{n} {k}" for k, n in counts.items())
    lines = ["# rigval batch summary", "", markdown_text(tally), ""]
    lines += [markdown_text(w) for w in campaign.warnings]
    lines += ["## Range gain over the dynamic schedule", ""]
    lines += md_table(ct.comparison_table(campaign.comparison)) or ["None.", ""]
    lines += ["### Every schedule over every other", ""]
    lines += md_table(ct.pairwise_table(campaign.groups, campaign.by)) or ["None.", ""]
    lines += [f"## Groups by {markdown_text(', '.join(campaign.by))}", ""]
    lines += md_table(ct.groups_table(campaign.groups, campaign.by)) or ["None.", ""]
    lines += ["## Outliers (robust z > 3.5)", ""]
    lines += md_table(ct.outliers_table(campaign.outliers, campaign.by)) or ["None.", ""]
    return "\n".join(lines)


def _interval(row: dict[str, Any]) -> dict[str, Any]:
    return {"mean": row["mean"], "std": row["std"], "ci95_low": row["ci_low"],
            "ci95_high": row["ci_high"], "n": row["n"]}


def group_entries(groups: pd.DataFrame, by: list[str]) -> list[dict[str, Any]]:
    """summary.json `groups`: per group its key, n and each KPI as {mean, std, ci95_low,
    ci95_high, n}; `range_km` and `wh_per_km` are the rig's."""
    out: dict[tuple, dict[str, Any]] = {}
    for row in groups.to_dict("records"):
        key = tuple(row[k] for k in by)
        entry = out.setdefault(key, {"key": dict(zip(by, key, strict=True)), "n": 0})
        entry["n"] = max(entry["n"], int(row["n"]))
        entry[row["kpi"]] = _interval(row)
        alias = {"rig_range_km": "range_km", "rig_wh_per_km": "wh_per_km"}.get(row["kpi"])
        if alias:
            entry[alias] = _interval(row)
    return list(out.values())


def comparison_entries(comparison: pd.DataFrame) -> list[dict[str, Any]]:
    """summary.json `comparisons`: per cycle, schedule and baseline the rig's range gain with
    its 95 % interval and Welch p-value, the simulation's gain, and whether it lies inside."""
    return [
        {"cycle": r["cycle"], "schedule": r["schedule"], "baseline": r["baseline"],
         "rig_gain_pct": r.get("rig_gain_pct"),
         "rig_gain_ci95": [r.get("rig_gain_ci_low_pct"), r.get("rig_gain_ci_high_pct")],
         "sim_gain_pct": r.get("sim_gain_pct"), "p_value": r.get("rig_p_value"),
         "sim_p_value": r.get("sim_p_value"), "paper_gain_pct": r.get("paper_gain_pct"),
         "sim_gain_inside_rig_ci95": r.get("sim_gain_inside_rig_ci95")}
        for r in comparison.to_dict("records")
    ]


def summary_json(
    sessions: list[SessionOutcome], campaign: Campaign, counts: dict[str, int]
) -> dict[str, Any]:
    """summary.json: the tally (with `analysed` and `reused`) and every campaign table."""

    def records(frame: pd.DataFrame) -> list[dict[str, Any]]:
        return json_safe(frame.to_dict("records"))

    return {
        "schema_version": SUMMARY_SCHEMA_VERSION,
        "rigval_version": rigval.__version__,
        "sessions": len(sessions),
        "analysed": sum(not s.reused for s in sessions),
        "reused": sum(s.reused for s in sessions),
        "status": counts,
        "verdict": "PASS" if counts.get("PASS", 0) == len(sessions) else "FAIL",
        "group_by": campaign.by,
        "groups": json_safe(group_entries(campaign.groups, campaign.by)),
        "comparisons": json_safe(comparison_entries(campaign.comparison)),
        "comparison_table": records(campaign.comparison),
        "gains": records(campaign.gains),
        "group_table": records(campaign.groups),
        "trends": records(campaign.trends),
        "outliers": records(campaign.outliers),
        "warnings": campaign.warnings,
    }


def write_summary(
    sessions: list[SessionOutcome],
    out_dir: Path,
    junit_path: str | Path | None = None,
    *,
    group_by: Sequence[str] = DEFAULT_GROUP_BY,
) -> dict[str, Path]:
    """Write summary.csv, .json, .html, .md, .rrd (and JUnit, one testsuite per session)
    with the campaign grouped by `group_by`; return the paths."""
    from rigval.analysis.reports.campaign_plots import campaign_figures
    from rigval.analysis.reports.campaign_rrd import write_campaign_rrd

    out_dir = Path(out_dir)
    frame = summary_frame(sessions)
    campaign = analyse_campaign(frame, [s.metadata for s in sessions], group_by)
    counts = {k: int((frame["status"] == k).sum()) for k in ("PASS", "FAIL", "ERROR")}
    paths = {kind: out_dir / f"summary.{kind}" for kind in ("csv", "json", "html", "md", "rrd")}
    frame.to_csv(paths["csv"], index=False)
    doc = summary_json(sessions, campaign, counts)
    paths["json"].write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    html = render_summary_html(frame, campaign, campaign_figures(campaign))
    paths["html"].write_text(html, encoding="utf-8")
    markdown = render_summary_markdown(campaign, counts)
    paths["md"].write_text(markdown, encoding="utf-8")
    write_campaign_rrd(paths["rrd"], campaign, markdown)
    if junit_path is not None:
        suites = [
            SessionResults(
                s.row["session"], s.results, s.error, float(s.row.get("elapsed_s") or 0.0)
            )
            for s in sessions
        ]
        paths["junit"] = write_junit(junit_path, suites)
    return paths
