"""The processes forked for one session's analysis and reports (`rigval.base.forked_workers`).

`report_workers()` forks, while the caller reads and decodes the recording:
- `analysis`, which loads the compiled code of the simulator and ISO 18571 (numba's set-up,
  ~0.7 s) and then simulates and analyses the decoded session (`pipeline.analyze_session`);
- `rrd`, which imports Rerun (~0.5 s) and then writes report.rrd while
  `write_reports(..., workers=)` writes the JSON, Markdown, HTML and JUnit files.
Where `fork` is not the platform's way (Windows, macOS) it gives None and everything runs
in-process, one after another, with the same results.
"""

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass

from rigval.base.forked_workers import ForkedWorker, forked_workers

RRD_MODULES = ("rerun", "rigval.analysis.reports.rrd_report")
ANALYSIS_MODULES = ("rigval.analysis.compiled",)
ANALYSIS_WARM_UP = ("rigval.analysis.compiled", "load_compiled", (), {})


@dataclass(frozen=True)
class ReportWorkers:
    """The forked workers of one session: `analysis` (None when not asked for) and `rrd`."""

    analysis: ForkedWorker | None
    rrd: ForkedWorker


@contextlib.contextmanager
def report_workers(analysis: bool = False) -> Iterator[ReportWorkers | None]:
    """ReportWorkers forked now (with `analysis` if asked for) and ended on leaving; None
    where fork is not the platform's way (not Linux): the work is then done in-process."""
    specs = {"analysis": (ANALYSIS_MODULES, ANALYSIS_WARM_UP)} if analysis else {}
    specs["rrd"] = (RRD_MODULES, None)
    with forked_workers(specs) as workers:
        yield None if workers is None else ReportWorkers(workers.get("analysis"),
                                                         workers["rrd"])
