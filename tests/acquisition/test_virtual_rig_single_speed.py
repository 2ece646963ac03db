"""The virtual rig with a one-gear vehicle: `rigval rig --vehicle one.toml` records a session
with the `none` schedule, the gear held at 1 and the motor at the one ratio."""

import numpy as np
import pytest

from rigval.acquisition.dbc import load_dbc, rig_dbc_path
from rigval.acquisition.recording_reader import read_metadata, read_raw
from rigval.analysis.decode import decode_frames
from rigval.cli.main import main
from tests.sims.geared_car import one_speed_toml


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """60 s of a user cycle (0 -> 60 -> 0 km/h) on the one-gear car, recorded by the CLI."""
    tmp = tmp_path_factory.mktemp("rig-one")
    cycle = tmp / "short.csv"
    cycle.write_text("time_s,speed_kmh\n0,0\n5,0\n25,60\n40,60\n55,0\n60,0\n")
    out = tmp / "x.mcap"
    code = main(["rig", "--vehicle", str(one_speed_toml(tmp / "one.toml")), "--cycle",
                 str(cycle), "--out", str(out), "--quiet"])
    return code, out


def test_rig_records_a_one_gear_session_with_no_schedule(session):
    code, out = session
    assert code == 0
    meta = read_metadata(out)["session"]
    assert (meta["schedule"], meta["vehicle"], meta["cycle"]) == ("none", "one.toml", "short.csv")
    assert float(meta["duration_s"]) > 60.0


def test_rig_one_gear_session_holds_gear_1_and_reaches_60_kmh(session):
    _, out = session
    tables = decode_frames(read_raw(out), load_dbc(rig_dbc_path()))
    tcu = tables["TCU_Status"]
    assert len(tcu) > 5000  # 10 ms over ~62 s
    assert set(tcu["Gear"]) == {1} and set(tcu["TargetGear"]) == {1}
    assert set(tcu["ShiftInProgress"]) == {0}
    speed = tables["MCU_Status"]["MotorSpeed"].to_numpy()
    # 60 km/h through 8.193 on 0.97 x 0.3217 m: 60 / 3.6 / 0.31205 x 8.193 x 60 / 2 pi = 4178 rpm
    assert np.max(speed) == pytest.approx(4178.0, rel=0.02)


def test_a_one_gear_session_analyses_against_its_simulation(session):
    """The recording carries its one-gear vehicle: the simulation runs with no schedule,
    nothing shifts, and the shift criterion is not applicable rather than FAILed."""
    from rigval.analysis.pipeline import analyze_recording
    from rigval.analysis.reports.criteria import NOT_APPLICABLE, evaluate, load_criteria

    _, out = session
    result = analyze_recording(out)
    report = result.report
    assert report["sim_source"] == "auto"
    assert report["not_applicable"] == {"gears": "one gear: nothing shifts"}
    assert report["signals"]["vehicle_speed_kmh"]["iso18571"]["grade"] in ("good", "excellent")
    assert report["shifts"]["counts"] == {"rig": {"up": 0, "down": 0},
                                          "sim": {"up": 0, "down": 0}}
    statuses = {r.criterion.name: r.status for r in evaluate(report, load_criteria())}
    assert statuses["gear_agreement"] == NOT_APPLICABLE
    assert not any("schedule" in w and "general" in w for w in report["warnings"])
