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

from rigval.base.forked_workers import ForkedWorker, WorkerSpec, forked_workers

ANALYSIS = WorkerSpec((), ("rigval.analysis.compiled", "load_compiled"))
# report.rrd is the last file written: its worker imports Rerun at a lower priority, in the
# time the caller and the analysis worker leave (on 2 cores they would otherwise share them
# three ways, and the analysis would wait)
RRD = WorkerSpec(("rerun", "rigval.analysis.reports.rrd_report"), nice=10)


@dataclass(frozen=True)
class ReportWorkers:
    """The forked workers of one session: `analysis` (None when not asked for) and `rrd`."""

    analysis: ForkedWorker | None
    rrd: ForkedWorker


@contextlib.contextmanager
def report_workers(analysis: bool = False) -> Iterator[ReportWorkers | None]:
    """ReportWorkers forked now (with `analysis` if asked for) and ended on leaving; None
    where fork is not the platform's way (not Linux): the work is then done in-process."""
    specs = {"analysis": ANALYSIS} if analysis else {}
    specs["rrd"] = RRD
    with forked_workers(specs) as workers:
        yield None if workers is None else ReportWorkers(workers.get("analysis"),
                                                         workers["rrd"])
