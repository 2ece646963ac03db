"""The running pytest test, as the plugin tells it: where a comparison's report goes and
how its path reaches the JUnit XML (`record_property`)."""

import contextvars
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path


@dataclass
class TestContext:
    """Lazily asked for, so a test that compares nothing gets no tmp dir."""

    tmp_dir: Callable[[], Path]
    record_property: Callable[[str, object], None]
    reports: int = 0


CURRENT: contextvars.ContextVar[TestContext | None] = contextvars.ContextVar(
    "rigval_test", default=None)


def write_report(comparison, report_dir: str | Path | None) -> None:
    """Write the comparison's report.html/.rrd to `report_dir`, else to the test's tmp dir
    (`rigval-report`, `-2`, ... per comparison) with its path recorded as the test
    property `rigval_report`; outside a test without `report_dir`, none."""
    from rigval.testing.report import write_comparison_report

    test = CURRENT.get()
    if report_dir is None and test is None:
        return
    if report_dir is None:
        test.reports += 1
        report_dir = test.tmp_dir() / ("rigval-report" + (f"-{test.reports}"
                                                           if test.reports > 1 else ""))
    comparison.report = write_comparison_report(comparison, Path(report_dir))
    if test is not None:
        test.record_property("rigval_report", str(comparison.report["html"]))
