"""Reports made by the two forked report workers equal the ones made in-process; a worker's
error is raised in the caller; a worker that dies is an error, not a hang."""

import multiprocessing
import signal
import subprocess
import sys

import pytest

from rigval.analysis.reports import report_workers, write_reports
from rigval.analysis.reports.report_workers import started
from rigval.base.errors import RigvalError

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="report workers fork (Linux only)")


def test_workers_write_the_same_reports_as_in_process(written, tmp_path):
    result, outcome, out = written
    with report_workers() as workers:
        assert workers is not None
        beside = write_reports(result, tmp_path, junit_path=tmp_path / "junit.xml",
                               workers=workers)
    assert list(beside.paths) == list(outcome.paths)
    for name in ("report.html", "report.json", "report.md", "junit.xml"):
        assert (tmp_path / name).read_bytes() == (out / name).read_bytes(), name
    assert (tmp_path / "report.rrd").stat().st_size > 1000
    assert beside.verdict == outcome.verdict


def test_a_worker_error_is_raised_in_the_caller():
    with report_workers() as workers:
        get = started(workers.plots, "rigval.base.errors", "RigvalError", "x")
        assert isinstance(get(), RigvalError)  # a return value comes back as is
        started(workers.plots, "json", "loads", "{not json")
        with pytest.raises(ValueError):
            workers.plots.result()
        assert started(workers.plots, "math", "hypot", 3.0, 4.0)() == 5.0  # still serving


def test_a_dead_worker_is_an_error_not_a_hang():
    with report_workers() as workers:
        started(workers.rrd, "os", "_exit", 3)
        with pytest.raises(RigvalError, match="exited with code 3"):
            workers.rrd.result()


def test_closing_a_busy_worker_ends_it(fake_result):
    """The caller failed while a worker was busy: leaving report_workers ends the worker
    (terminated, not waited for), with an unread task still queued."""
    with report_workers() as workers:
        started(workers.plots, "time", "sleep", 60.0)
        started(workers.plots, "rigval.analysis.reports.plots", "all_figures",
                fake_result.aligned, fake_result.shifts)
        ours = [p for p in multiprocessing.active_children() if p.name.startswith("rigval-report")]
        assert len(ours) == 2
    assert not any(p.is_alive() for p in ours)
    sleeper = [p for p in ours if "matplotlib" in p.name]
    assert [p.exitcode for p in sleeper] == [-signal.SIGTERM]


def test_closing_ends_a_worker_forked_from_a_process_with_a_sigterm_handler():
    """A library in the caller (as in a pytest worker that ran Dask) made SIGTERM raise: the
    forked worker then ran its exit handlers, flushing a result no one reads, and closing
    hung. It ends now (a subprocess: a hang fails the test instead of stalling the suite)."""

    code = (
        "import signal, sys\n"
        "signal.signal(signal.SIGTERM, lambda *a: sys.exit(1))\n"
        "from rigval.analysis.reports.report_workers import report_workers, started\n"
        "with report_workers() as w:\n"
        "    started(w.plots, 'time', 'sleep', 60.0)\n"
        "    started(w.plots, 'json', 'dumps', 'x' * 10_000_000)\n"
        "print('closed')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == "closed", done.stderr
