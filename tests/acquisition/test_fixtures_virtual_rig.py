"""The replay fixtures in recordings/: what they hold, that they decode to the expected
signals, that analysis runs on them, and that regenerating one gives the same bytes."""

import hashlib
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from rigval.acquisition.raw_frames import FLAG_ERROR
from rigval.acquisition.recording_reader import read_bus_dbcs, read_metadata, read_raw
from rigval.analysis.decode import canonical_series, decode_recording

RECORDINGS = Path(__file__).resolve().parents[2] / "recordings"
FIXTURES = {"nedc-economic": ("nedc", "economic"), "udds-economic": ("udds", "economic"),
            "nedc-dynamic": ("nedc", "dynamic")}


def _make_fixtures_module():
    spec = importlib.util.spec_from_file_location("make_fixtures",
                                                  RECORDINGS / "make_fixtures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_fixture_metadata_and_size(name):
    path = RECORDINGS / f"{name}.mcap"
    assert path.stat().st_size < 6e6
    session = read_metadata(path)["session"]
    cycle, schedule = FIXTURES[name]
    assert (session["cycle"], session["schedule"], session["vehicle"], session["rig"]) == (
        cycle, schedule, "c70gb", "virtual")
    assert _make_fixtures_module().FIXTURES[name][:2] == (cycle, schedule)


@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_fixture_decodes_to_expected_signals(name):
    path = RECORDINGS / f"{name}.mcap"
    db = read_bus_dbcs(path)["rig"]
    series = canonical_series(decode_recording(path), db)
    for signal in ("vehicle_speed_kmh", "target_speed_kmh", "motor_speed_rpm",
                   "motor_torque_nm", "dc_voltage_v", "dc_current_a", "soc_pct", "gear",
                   "supply_voltage_v", "halfshaft_torque_nm"):
        assert signal in series, signal
    t, v = series["vehicle_speed_kmh"]
    tt, target = series["target_speed_kmh"]
    rmse = np.sqrt(np.mean((v - np.interp(t, tt, target)) ** 2))
    assert rmse < 1.5  # the rig follows the cycle (J2951 practice: RMSSE < 1.3 km/h)
    assert target.max() == pytest.approx(120.0 if name.startswith("nedc") else 91.25, abs=0.1)
    _, soc = series["soc_pct"]
    assert soc[0] == pytest.approx(95.0, abs=0.01)
    assert 84.0 < soc[-1] < 89.0
    _, volts = series["dc_voltage_v"]
    assert volts.min() > 370.0 and volts.max() < 381.0  # 380 V supply, droop, ripple
    _, gear = series["gear"]
    assert set(np.unique(gear)) == {1.0, 2.0}
    session = read_metadata(path)["session"]
    frames = read_raw(path)
    assert int(np.count_nonzero(frames.flags & FLAG_ERROR)) == int(session["rig_error_frames"])
    assert len(frames) == (int(session["rig_frames_sent"]) - int(session["rig_lost_frames"]))


@pytest.mark.slow
def test_regenerated_fixture_is_byte_identical(tmp_path):
    """If this fails after a deliberate model change: python recordings/make_fixtures.py."""
    path = _make_fixtures_module().make("nedc-dynamic", tmp_path)
    # Compare digests: pytest's diff of two multi-MB bytes objects takes many minutes.
    fresh = hashlib.sha256(path.read_bytes()).hexdigest()
    stored = hashlib.sha256((RECORDINGS / "nedc-dynamic.mcap").read_bytes()).hexdigest()
    assert fresh == stored, "fixture out of date: regenerate with python recordings/make_fixtures.py"


@pytest.mark.slow
def test_regenerated_session_fixture_is_byte_identical(tmp_path):
    """The rotated two-bus session: the same segment files, byte for byte."""
    folder = _make_fixtures_module().make("ece3-pt-dyno", tmp_path)
    stored = RECORDINGS / "ece3-pt-dyno"
    fresh = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.glob("*.mcap")}
    assert len(fresh) == 4
    assert fresh == {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
                     for p in stored.glob("*.mcap")}, "regenerate: python recordings/make_fixtures.py"


@pytest.mark.slow
def test_analysis_runs_on_a_fixture(nedc_economic_analysed):
    """The shared `rigval analyze` of nedc-economic (tests/conftest.py)."""
    report = json.loads((nedc_economic_analysed["out"] / "report.json").read_text())
    assert report["signals"]["vehicle_speed_kmh"]["iso18571"]["grade"] in ("excellent", "good")
    assert report["time_offset_s"] == pytest.approx(1.734, abs=0.2)
    assert 80.0 < report["range_km"] < 150.0
