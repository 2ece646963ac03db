"""`rigval analyze` on a fixture writes every report, judges the criteria and sets the exit code."""

import json
import xml.etree.ElementTree as ET
from pathlib import Path

from rigval.cli.main import main

FIXTURE = Path(__file__).resolve().parents[2] / "recordings" / "nedc-economic.mcap"


def test_analyze_writes_reports_and_exit_code_follows_criteria(tmp_path, capsys):
    strict = tmp_path / "strict.toml"
    strict.write_text(
        '[[criterion]]\nname = "impossible_rmsse"\nmetric = "j2951.rmsse_kmh"\nmax = 0.0\n'
    )
    out = tmp_path / "out"
    junit = tmp_path / "junit.xml"
    code = main(
        [
            "analyze",
            str(FIXTURE),
            "--out",
            str(out),
            "--criteria",
            str(strict),
            "--junit",
            str(junit),
        ]
    )
    assert code == 1  # the RMSSE of a real drive is never exactly 0
    for name in ("report.json", "report.md", "report.html", "report.rrd", "aligned.parquet"):
        assert (out / name).stat().st_size > 0, name
    report = json.loads((out / "report.json").read_text())
    assert report["verdict"] == "FAIL"
    assert report["j2951"]["rmsse_kmh"] > 0
    cases = ET.parse(junit).getroot().iter("testcase")
    [case] = [c for c in cases if c.get("name") == "impossible_rmsse"]
    assert case.find("failure") is not None
    assert "verdict: FAIL (impossible_rmsse)" in capsys.readouterr().out
