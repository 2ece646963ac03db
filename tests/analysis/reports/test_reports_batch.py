"""rigval batch on a real local Dask cluster (one worker process) with a fake analysis injected."""

import xml.etree.ElementTree as ET

import pandas as pd
import pytest

from rigval.analysis.batch import (
    expand_paths,
    local_cluster,
    longest_first,
    run_batch,
    session_names,
)
from rigval.analysis.reports.criteria import parse_criteria
from rigval.base.errors import RigvalError

from .fake_batch import fake_analyze, write_inputs

CRITERIA = parse_criteria(
    {
        "criterion": [
            {"name": "rmsse", "metric": "j2951.rmsse_kmh", "max": 1.0},
            {
                "name": "speed_grade",
                "metric": "signals.vehicle_speed_kmh.iso18571.grade",
                "min_grade": "good",
            },
        ]
    }
)


def test_expand_and_name(tmp_path):
    a = write_inputs(tmp_path / "a", {"run1": {}, "run2": {}})
    b = write_inputs(tmp_path / "b", {"run1": {}})
    (tmp_path / "a" / "notes.txt").write_text("not a recording")
    found = expand_paths([tmp_path / "a", b[0], a[0]])  # a[0] twice: kept once
    assert found == [a[0], a[1], b[0]]
    assert session_names(found) == ["run1", "run2", "run1-2"]
    with pytest.raises(RigvalError, match="recording not found"):
        expand_paths([tmp_path / "nope.mcap"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(RigvalError, match="no .mcap recordings"):
        expand_paths([tmp_path / "empty"])


def test_expanded_paths_are_absolute(tmp_path, monkeypatch):
    """Workers of a remote cluster have their own cwd: relative inputs go out absolute."""
    a = write_inputs(tmp_path / "in", {"run1": {}, "run2": {}})
    monkeypatch.chdir(tmp_path)
    assert expand_paths(["in", "in/run2.mcap"]) == [p.resolve() for p in a]
    assert all(p.is_absolute() for p in expand_paths(["in"]))
    with pytest.raises(RigvalError, match=r"recording not found: in/nope\.mcap$"):
        expand_paths(["in/nope.mcap"])


def test_longest_first(tmp_path):
    sizes = {"short": 10, "long": 300, "mid": 120, "mid_too": 120}
    paths = []
    for name, size in sizes.items():
        paths.append(tmp_path / f"{name}.mcap")
        paths[-1].write_bytes(b"x" * size)
    order = longest_first(paths, list(sizes))
    assert [n for _, n in order] == ["long", "mid", "mid_too", "short"]  # ties keep input order
    assert [p.stat().st_size for p, _ in order] == [300, 120, 120, 10]


def test_local_cluster_needs_a_worker():
    with pytest.raises(RigvalError, match="--workers must be >= 1, got 0"):
        local_cluster(0)


@pytest.mark.slow
def test_batch_on_local_cluster(tmp_path, dask_scheduler):
    inputs = write_inputs(
        tmp_path / "in",
        {
            "good": {"duration_s": 60.0, "rmsse_kmh": 0.5},
            "bad_rmsse": {"duration_s": 60.0, "rmsse_kmh": 1.7, "seed": 1},
            "broken": {"broken": True},
        },
    )
    out = tmp_path / "out"
    outcome = run_batch(
        inputs[:2] + [tmp_path / "in"],
        out,
        scheduler=dask_scheduler,
        criteria=CRITERIA,
        junit_path=out / "junit.xml",
        analyze=fake_analyze,
        progress=False,
    )
    # handed to the one worker one at a time (it never holds a second), largest file first;
    # the summary keeps the input order
    started = [line.split() for line in (tmp_path / "in" / "analysed.log").read_text().splitlines()]
    assert started == [["bad_rmsse.mcap", "1"], ["good.mcap", "1"], ["broken.mcap", "1"]]
    status = {s.row["session"]: s.row["status"] for s in outcome.sessions}
    assert status == {"good": "PASS", "bad_rmsse": "FAIL", "broken": "ERROR"}
    assert outcome.exit_code == 1
    summary = pd.read_csv(out / "summary.csv")
    assert list(summary["session"]) == ["good", "bad_rmsse", "broken"]
    assert summary.loc[1, "failed_criteria"] == "rmsse"
    assert summary.loc[1, "rmsse_kmh"] == 1.7
    assert (
        summary.loc[0, "cycle"] == "NEDC"
        and summary.loc[0, "grade.vehicle_speed_kmh"] == "excellent"
    )
    assert "truncated recording" in summary.loc[2, "error"]
    for name in ("good", "bad_rmsse"):
        assert {p.name for p in (out / name).iterdir()} >= {
            "report.json",
            "report.html",
            "report.rrd",
            "report.md",
        }
    assert (out / "broken" / "error.txt").read_text().startswith("Traceback")
    page = (out / "summary.html").read_text()
    assert '<a href="good/report.html">good</a>' in page and "Batch: FAIL" in page
    root = ET.parse(out / "junit.xml").getroot()
    suites = {s.get("name"): s for s in root.findall("testsuite")}
    assert set(suites) == {"good", "bad_rmsse", "broken"}
    assert suites["bad_rmsse"].get("failures") == "1" and suites["broken"].get("errors") == "1"
    assert root.get("tests") == "5"


def _heavy_after_batch_import() -> dict[str, bool]:
    """On a worker: which heavy libraries importing the batch module (what unpickling a
    batch task does) leaves loaded."""
    import sys

    import rigval.analysis.batch  # noqa: F401

    return {m: sys.modules.get(m) is not None for m in ("asammdf", "sympy", "scipy.stats")}


def test_batch_workers_import_only_what_a_session_uses(dask_scheduler):
    """The local cluster's workers defer imports as the CLI does (a preload): a batch task
    brings in neither asammdf with sympy (~2 s per worker) nor scipy.stats (~0.6 s), which
    only the caller's campaign summary uses."""
    from distributed import Client

    with Client(dask_scheduler) as client:
        loaded = client.run(_heavy_after_batch_import)
    assert list(loaded.values()) == [{"asammdf": False, "sympy": False, "scipy.stats": False}]
