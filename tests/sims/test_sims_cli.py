"""`rigval sim` and `rigval accel`: JSON keys, text output, trace files, one-line errors."""

import json
import subprocess
import sys

import pandas as pd
import pytest

from rigval.base.signals import SIM_RESULT_COLUMNS
from rigval.cli.main import main

SIM_KEYS = {"cycle", "schedule", "distance_km", "dc_energy_kwh", "consumption_wh_per_km",
            "soc_start_pct", "soc_end_pct", "range_km", "upshifts", "downshifts", "rmsse_kmh",
            "max_speed_error_kmh"}


def test_sim_json_has_required_keys(capsys):
    assert main(["sim", "--cycle", "nedc", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary.keys() >= SIM_KEYS
    assert summary["cycle"] == "nedc" and summary["schedule"] == "general"
    assert 150 <= summary["consumption_wh_per_km"] <= 200
    assert summary["max_speed_error_kmh"] < 2.0


def test_sim_text_and_trace_files(tmp_path, capsys):
    for suffix in (".csv", ".parquet"):
        out = tmp_path / f"trace{suffix}"
        assert main(["sim", "--cycle", "udds", "--dt", "0.05", "--output-dt", "1",
                     "--out", str(out)]) == 0
        text = capsys.readouterr().out
        assert "consumption_wh_per_km" in text and "Wh/km" in text
        frame = pd.read_csv(out) if suffix == ".csv" else pd.read_parquet(out)
        assert tuple(frame.columns) == SIM_RESULT_COLUMNS and len(frame) == 1370


def test_sim_user_cycle_and_schedule_file(tmp_path, capsys):
    cyc = tmp_path / "ramp.csv"
    cyc.write_text("time_s,speed_kmh\n0,0\n20,60\n40,60\n60,0\n")
    sched = tmp_path / "s.toml"
    sched.write_text('name = "late"\nkind = "speed-only"\n[[pair]]\nfrom_gear = 1\n'
                     'up = [[55, 0], [55, 1]]\ndown = [[45, 0], [45, 1]]\n')
    assert main(["sim", "--cycle", str(cyc), "--schedule", str(sched), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["cycle"] == "ramp" and s["schedule"] == "late" and s["upshifts"] == 1


def test_accel_json(capsys):
    assert main(["accel", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["t_0_100_s"] == pytest.approx(13.78, rel=0.05)  # paper; issue 3 target 5 %


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["sim", "--cycle", "no-such-cycle.csv"], "no-such-cycle.csv"),
        (["sim", "--schedule", "fastest"], "unknown schedule 'fastest'"),
        (["sim", "--out", "trace.xlsx"], "trace.xlsx"),
        (["accel", "--vehicle", "missing.toml"], "missing.toml"),
        (["accel", "--dt", "0"], "dt_s must be a number in (0, 1] s"),
    ],
)
def test_user_errors_exit_2_with_one_line(argv, needle, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "rigval.cli.main", *argv], capture_output=True,
                          text=True, cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in proc.stderr
    assert lines[0].startswith(f"rigval {argv[0]}: error:")
