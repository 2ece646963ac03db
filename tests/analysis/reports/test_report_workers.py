"""Reports made by the forked report workers, and an analysis by the analysis worker, equal
the ones made in-process; a worker's error is raised in the caller; a worker that dies is an
error, not a hang."""

import json
import multiprocessing
import os
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from rigval.analysis.pipeline import analyze_recording, json_safe
from rigval.analysis.reports import report_workers, write_reports
from rigval.base.errors import RigvalError
from rigval.base.forked_workers import started

SESSION = Path(__file__).resolve().parents[3] / "recordings" / "ece3-pt-dyno"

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


def test_the_analysis_worker_gives_the_in_process_analysis():
    """The simulation and the frames' analysis run on the analysis worker (a 4-segment
    session): the same report and aligned frame, bit for bit, warnings included."""
    alone = analyze_recording(SESSION)
    with report_workers(analysis=True) as workers:
        beside = analyze_recording(SESSION, worker=workers.analysis)
    assert json.dumps(json_safe(beside.report)) == json.dumps(json_safe(alone.report))
    pd.testing.assert_frame_equal(beside.aligned, alone.aligned, check_exact=True)
    assert beside.warnings == alone.warnings and beside.report["sim_source"] == "auto"


def test_with_the_analysis_worker_the_caller_loads_no_compiled_code():
    """The caller reads the recording; numba (and the scipy it loads) stay in the worker."""
    code = (
        "import sys\n"
        "from rigval.analysis.pipeline import analyze_recording\n"
        "from rigval.analysis.reports import report_workers\n"
        "with report_workers(analysis=True) as w:\n"
        f"    r = analyze_recording({str(SESSION)!r}, worker=w.analysis)\n"
        "print(r.report['sim_source'], sorted(m for m in ('numba', 'scipy') if m in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["auto", "[]"]


def test_the_rrd_worker_runs_at_a_lower_priority():
    """report.rrd comes last: its worker imports Rerun at niceness +10 (the analysis worker,
    on the critical path, at the caller's)."""
    with report_workers(analysis=True) as workers:
        assert started(workers.rrd, "os", "nice", 0)() == os.nice(0) + 10
        assert started(workers.analysis, "os", "nice", 0)() == os.nice(0)


def test_a_worker_error_is_raised_in_the_caller():
    with report_workers() as workers:
        get = started(workers.rrd, "rigval.base.errors", "RigvalError", "x")
        assert isinstance(get(), RigvalError)  # a return value comes back as is
        started(workers.rrd, "json", "loads", "{not json")
        with pytest.raises(ValueError):
            workers.rrd.result()
        assert started(workers.rrd, "math", "hypot", 3.0, 4.0)() == 5.0  # still serving
        assert started(workers.rrd, "builtins", "sorted", [2, 1], reverse=True)() == [2, 1]


def test_a_dead_worker_is_an_error_not_a_hang():
    with report_workers() as workers:
        started(workers.rrd, "os", "_exit", 3)
        with pytest.raises(RigvalError, match="exited with code 3"):
            workers.rrd.result()


def test_closing_a_busy_worker_ends_it(fake_result):
    """The caller failed while a worker was busy: leaving report_workers ends the worker
    (terminated, not waited for), with an unread task still queued."""
    with report_workers() as workers:
        started(workers.rrd, "time", "sleep", 60.0)
        started(workers.rrd, "rigval.analysis.reports.rrd_report", "write_rrd",
                Path("never.rrd"), fake_result.aligned, fake_result.shifts)
        ours = [p for p in multiprocessing.active_children() if p.name.startswith("rigval-worker")]
        assert len(ours) == len(vars(workers)) - (workers.analysis is None)
    assert not any(p.is_alive() for p in ours)
    sleeper = [p for p in ours if p.name == "rigval-worker-rrd"]
    assert [p.exitcode for p in sleeper] == [-signal.SIGTERM]


def test_closing_ends_a_worker_forked_from_a_process_with_a_sigterm_handler():
    """A library in the caller (as in a pytest worker that ran Dask) made SIGTERM raise: the
    forked worker then ran its exit handlers, flushing a result no one reads, and closing
    hung. It ends now (a subprocess: a hang fails the test instead of stalling the suite)."""

    code = (
        "import signal, sys\n"
        "signal.signal(signal.SIGTERM, lambda *a: sys.exit(1))\n"
        "from rigval.analysis.reports import report_workers\n"
        "from rigval.base.forked_workers import started\n"
        "with report_workers() as w:\n"
        "    started(w.rrd, 'time', 'sleep', 60.0)\n"
        "    started(w.rrd, 'json', 'dumps', 'x' * 10_000_000)\n"
        "print('closed')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == "closed", done.stderr
