"""Reports of one analysis: report.rrd (Rerun), report.html, report.md, report.json, JUnit XML.

`write_reports(result, out_dir)` judges the acceptance criteria and writes every file; the
exit code it returns is 1 when a criterion FAILs. Layout and criteria format: docs/reports.md.
"""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rigval.analysis.pipeline import json_safe, write_report_json
from rigval.base.forked_workers import started

from .criteria import (
    FAIL,
    Criterion,
    CriterionResult,
    evaluate,
    load_criteria,
    verdict,
    verdict_text,
)
from .derived import with_derived
from .junit_report import SessionResults, write_junit
from .markdown_report import render_markdown, session_name
from .report_workers import ReportWorkers, report_workers

__all__ = ["ReportOutcome", "write_reports", "report_workers", "load_criteria", "json_safe"]


@dataclass
class ReportOutcome:
    """What write_reports did: files written, each criterion's verdict, the overall verdict."""

    paths: dict[str, Path]
    results: list[CriterionResult]
    verdict: str
    session: str
    report: dict[str, Any] = field(repr=False, default_factory=dict)

    @property
    def exit_code(self) -> int:
        """0 when the session passed, 1 when a criterion FAILed or none could be judged."""
        return 1 if self.verdict == FAIL else 0

    @property
    def verdict_text(self) -> str:
        """The verdict and what it rests on ("PASS: 6 criteria judged, 5 not applicable: ...")."""
        return verdict_text(self.results)

    @property
    def failed(self) -> list[str]:
        return [r.criterion.name for r in self.results if r.status == FAIL]


def write_reports(
    result: Any,
    out_dir: str | Path,
    criteria: str | Path | list[Criterion] | None = None,
    junit_path: str | Path | None = None,
    *,
    formats: tuple[str, ...] = ("json", "md", "html", "rrd"),
    workers: ReportWorkers | None = None,
) -> ReportOutcome:
    """Judge `criteria` (a TOML path, parsed criteria, or None for the defaults) on an
    AnalysisResult and write report.{json,md,html,rrd} into out_dir (+ JUnit XML if asked);
    `workers` (report_workers()) write report.rrd in parallel; the HTML figures are drawn here.

    report.json is the analysis report plus `range_vs_sim`, `criteria` and `verdict`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    crit = criteria if isinstance(criteria, list) else load_criteria(criteria)
    report = json_safe(with_derived(result.report, result.aligned))
    results = evaluate(report, crit)
    overall = verdict(results)
    report["criteria"] = [r.to_dict() for r in results]
    report["verdict"] = overall
    report["verdict_text"] = verdict_text(results)
    name = session_name(report)
    markdown = render_markdown(report, results, overall)
    figures = (result.aligned, result.shifts, result.operating_points)
    segments = report.get("segments")
    # report.rrd is made meanwhile by the worker if given
    rrd_file = started(workers and workers.rrd, f"{__name__}.rrd_report", "write_rrd",
                       out / "report.rrd", *figures, markdown, segments, report.get("cycle")
                       ) if "rrd" in formats else None
    paths: dict[str, Path] = {}
    if "json" in formats:
        paths["json"] = write_report_json(report, out)
    if "md" in formats:
        paths["md"] = out / "report.md"
        paths["md"].write_text(markdown, encoding="utf-8")
    if "html" in formats:
        from .html_report import render_html
        from .plots import report_figures

        paths["html"] = out / "report.html"
        drawn = report_figures(*figures, segments or [], report.get("cycle"))
        html = render_html(report, results, overall, *drawn)
        paths["html"].write_text(html, encoding="utf-8")
    if rrd_file is not None:
        paths["rrd"] = rrd_file()
    if junit_path is not None:
        paths["junit"] = write_junit(junit_path, [SessionResults(name, results)])
    return ReportOutcome(paths, results, overall, name, report)
