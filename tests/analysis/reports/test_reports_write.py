"""write_reports end to end on the fake result: files, report.json content, JUnit, exit code."""

import json
import xml.etree.ElementTree as ET

import numpy as np

from rigval.analysis.reports import write_reports
from rigval.analysis.reports.criteria import parse_criteria
from rigval.analysis.reports.derived import extrapolated_range_km, sim_range_km
from rigval.analysis.reports.junit_report import SessionResults, write_junit

from .fake_result import make_result


def test_files_and_json(written):
    result, outcome, out = written
    assert set(outcome.paths) == {"json", "md", "html", "rrd", "junit"}
    assert all(p.exists() and p.stat().st_size > 0 for p in outcome.paths.values())
    report = json.loads((out / "report.json").read_text())
    assert report["verdict"] == outcome.verdict == "FAIL"  # the fake has one speed violation
    by_name = {c["name"]: c for c in report["criteria"]}
    assert by_name["speed_tolerance_violations"]["status"] == "FAIL"
    assert by_name["speed_tolerance_violations"]["measured"] == 1
    assert by_name["speed_rmsse"]["status"] == "PASS"
    assert report["j2951"] == result.report["j2951"]
    assert outcome.exit_code == 1 and outcome.failed == ["speed_tolerance_violations"]
    md = (out / "report.md").read_text()
    assert md.splitlines()[2] == "## Verdict: **FAIL**"


def test_junit_parses_back(written):
    _, outcome, out = written
    root = ET.parse(out / "junit.xml").getroot()
    (suite,) = root.findall("testsuite")
    assert suite.get("name") == "nedc-economic"
    cases = suite.findall("testcase")
    assert [c.get("name") for c in cases] == [r.criterion.name for r in outcome.results]
    assert suite.get("tests") == str(len(cases)) and suite.get("failures") == "1"
    (failure,) = [c.find("failure") for c in cases if c.find("failure") is not None]
    assert failure.get("message") == "speed_violations.count = 1 violates <= 0"
    assert "measured: 1" in failure.text and "limit: <= 0" in failure.text


def test_exit_code_zero_when_all_pass(tmp_path):
    criteria = parse_criteria(
        {
            "criterion": [
                {"name": "rmsse", "metric": "j2951.rmsse_kmh", "max": 1.0},
                {
                    "name": "torque",
                    "metric": "signals.motor_torque_nm.iso18571.grade",
                    "min_grade": "fair",
                },
                {"name": "absent", "metric": "no.such", "max": 1.0, "required": False},
            ]
        }
    )
    outcome = write_reports(make_result(60.0), tmp_path, criteria, formats=("json",))
    assert [r.status for r in outcome.results] == ["PASS", "PASS", "SKIP"]
    assert outcome.verdict == "PASS" and outcome.exit_code == 0
    assert set(outcome.paths) == {"json"}


def test_nan_becomes_null(tmp_path):
    result = make_result(60.0)
    result.report["j2951"]["rmsse_kmh"] = float("nan")
    result.report["drift_ppm"] = np.float32(2.5)
    outcome = write_reports(result, tmp_path, formats=("json",))
    report = json.loads((tmp_path / "report.json").read_text())  # strict JSON: no NaN token
    assert report["j2951"]["rmsse_kmh"] is None and report["drift_ppm"] == 2.5
    assert {r.criterion.name: r.status for r in outcome.results}["speed_rmsse"] == "FAIL"


def test_sim_range_uses_the_paper_formula():
    # paper Table 3, rig NEDC: 93.7 -> 86.2 % over 11 km -> 124.66 km
    assert abs(extrapolated_range_km(11.0, 93.7, 86.2) - 124.67) < 0.01
    assert np.isnan(extrapolated_range_km(11.0, 90.0, 90.0))
    result = make_result(300.0)
    a = result.aligned
    dist = np.trapezoid(a["sim.vehicle_speed_kmh"], a["time_s"]) / 3600
    expected = dist * 85 / (a["sim.soc_pct"].iloc[0] - a["sim.soc_pct"].iloc[-1])
    assert abs(sim_range_km(a) - expected) < 1e-9


def test_junit_error_session(tmp_path):
    path = write_junit(tmp_path / "j.xml", [SessionResults("broken", error="recording truncated")])
    root = ET.parse(path).getroot()
    assert root.get("errors") == "1" and root.get("tests") == "1"
    assert root.find("testsuite/testcase/error").get("message") == "recording truncated"


def test_minimal_result_still_reports(tmp_path):
    """No simulation, no shifts, no operating points: every file is written, criteria FAIL."""
    import pandas as pd

    from .fake_result import FakeResult

    aligned = pd.DataFrame(
        {"time_s": np.arange(20) * 0.1, "rig.vehicle_speed_kmh": np.linspace(0, 10, 20)}
    )
    result = FakeResult(
        report={"warnings": ["no simulation"]},
        aligned=aligned,
        shifts=pd.DataFrame(),
        operating_points=None,
    )
    outcome = write_reports(result, tmp_path)
    assert set(outcome.paths) == {"json", "md", "html", "rrd"}
    assert outcome.verdict == "FAIL" and outcome.exit_code == 1
    assert "no simulation" in (tmp_path / "report.html").read_text()
