"""`rigval view` and `rigval batch` command lines (no viewer is started: no display in tests)."""

import shutil
import subprocess
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from rigval.cli import view
from rigval.cli.main import main


def test_view_without_display_says_how(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    f = tmp_path / "report.rrd"
    f.write_bytes(b"")
    assert main(["view", str(f)]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and f"rerun {f}" in out and "--serve-web" in out


def test_view_with_display_spawns_rerun(tmp_path, monkeypatch, capsys):
    calls = []
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(subprocess, "Popen", lambda cmd, **kw: calls.append((cmd, kw)))
    f = tmp_path / "report.rrd"
    f.write_bytes(b"")
    assert main(["view", str(f)]) == 0
    ((cmd, kw),) = calls
    assert cmd == [view.rerun_executable(), str(f)] and kw["start_new_session"]


def test_view_errors(tmp_path, capsys):
    assert main(["view", str(tmp_path / "missing.rrd")]) == 2
    assert "file not found" in capsys.readouterr().err
    f = tmp_path / "notes.txt"
    f.write_text("x")
    assert main(["view", str(f)]) == 2
    assert "cannot view .txt" in capsys.readouterr().err


def test_batch_missing_input_is_a_user_error(tmp_path, capsys):
    assert main(["batch", str(tmp_path / "none.mcap"), "--out", str(tmp_path / "o")]) == 2
    assert "recording not found" in capsys.readouterr().err


def test_batch_bad_criteria_is_a_user_error(tmp_path, capsys):
    rec = tmp_path / "a.mcap"
    rec.write_bytes(b"")
    bad = tmp_path / "c.toml"
    bad.write_text('[[criterion]]\nname = "x"\nmetric = "y"\nmax = "high"\n')
    assert main(["batch", str(rec), "--criteria", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "criterion[0].max" in err and str(bad) in err


def test_batch_group_by_needs_a_key(tmp_path, capsys):
    assert main(["batch", str(tmp_path), "--group-by", " , ", "--out", str(tmp_path / "o")]) == 2
    assert "--group-by needs at least one key" in capsys.readouterr().err


FIXTURE = Path(__file__).resolve().parents[3] / "recordings" / "nedc-economic.mcap"


@pytest.mark.skipif(not FIXTURE.exists(), reason="fixture recordings/nedc-economic.mcap missing")
def test_view_decodes_a_recording_into_an_rrd(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rec = tmp_path / "run.mcap"
    shutil.copyfile(FIXTURE, rec)
    assert main(["view", str(rec)]) == 0
    rrd = tmp_path / "run.view.rrd"
    assert f"rerun {rrd}" in capsys.readouterr().out
    entities = {c.entity_path for c in RrdReader(rrd).stream()}
    assert {"/signals/vehicle_speed_kmh", "/signals/motor_torque_nm", "/session"} <= entities


def test_view_of_a_bad_recording_is_a_user_error(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    bad = tmp_path / "junk.mcap"
    bad.write_bytes(b"not an mcap file")
    assert main(["view", str(bad)]) == 2
    assert "junk.mcap" in capsys.readouterr().err
