"""`rigval analyze` on a fixture writes every report, judges the criteria and sets the exit code."""

import json
import xml.etree.ElementTree as ET


def test_analyze_writes_reports_and_exit_code_follows_criteria(nedc_economic_analysed):
    """The shared run (tests/conftest.py): the fixture against an RMSSE of at most 0."""
    code, out, junit = (nedc_economic_analysed[k] for k in ("code", "out", "junit"))
    assert code == 1  # the RMSSE of a real drive is never exactly 0
    for name in ("report.json", "report.md", "report.html", "report.rrd", "aligned.parquet"):
        assert (out / name).stat().st_size > 0, name
    report = json.loads((out / "report.json").read_text())
    assert report["verdict"] == "FAIL"
    assert report["j2951"]["rmsse_kmh"] > 0
    cases = ET.parse(junit).getroot().iter("testcase")
    [case] = [c for c in cases if c.get("name") == "impossible_rmsse"]
    assert case.find("failure") is not None
    assert "verdict: FAIL: 1 criterion judged (impossible_rmsse)" in nedc_economic_analysed["printed"]
