"""Operating-point distributions and mean efficiency on hand-built traces."""

import numpy as np
import pandas as pd
import pytest

from rigval.analysis.operating_points import default_edges, distribution, operating_points
from rigval.base.errors import RigvalError

from .vehicle_file import OTHER_MOTOR, SHIPPED_TOML, rrd_efficiency_map, vehicle_file


def test_time_and_energy_weights_hand_case():
    t = np.arange(0, 10.0, 1.0)  # 10 samples of 1 s
    n = np.where(t < 5, 1000.0, 4000.0)
    q = np.where(t < 5, 100.0, -50.0)
    eta = np.where(t < 5, 0.9, 0.8)
    se, te = default_edges()
    time_grid, energy_grid, s = distribution(t, n, q, se, te, eta)
    assert time_grid.sum() == pytest.approx(10.0)
    p1 = 1000 * 2 * np.pi / 60 * 100  # W
    p2 = 4000 * 2 * np.pi / 60 * 50
    assert s["motoring_energy_kwh"] == pytest.approx(5 * p1 / 3.6e6)
    assert s["generating_energy_kwh"] == pytest.approx(5 * p2 / 3.6e6)
    assert energy_grid.sum() == pytest.approx(5 * (p1 + p2) / 3.6e6)
    assert s["mean_efficiency_time"] == pytest.approx(0.85)
    assert s["mean_efficiency_energy"] == pytest.approx((0.9 * p1 + 0.8 * p2) / (p1 + p2))
    i = np.searchsorted(se, 1000.0, side="right") - 1
    j = np.searchsorted(te, 100.0, side="right") - 1
    assert time_grid[i, j] == pytest.approx(5.0)


def test_operating_points_rig_and_sim_with_model():
    t = np.arange(0, 5.0, 1.0)
    aligned = pd.DataFrame(
        {
            "time_s": t,
            "rig.motor_speed_rpm": 3000.0,
            "rig.motor_torque_nm": 100.0,
            "sim.motor_speed_rpm": 3000.0,
            "sim.motor_torque_nm": 90.0,
        }
    )
    op = operating_points(aligned, efficiency_fn=lambda n, q: np.full_like(n, 0.93))
    assert set(op.time_s) == {"rig", "sim"}
    assert op.summary["rig"]["mean_efficiency_time"] == pytest.approx(0.93)
    assert op.summary["sim"]["efficiency_source"] == "rigval.sims.motor"
    assert operating_points(pd.DataFrame({"time_s": t})) is None


def _motor_trace() -> pd.DataFrame:
    t = np.arange(0, 100.0, 0.1)
    return pd.DataFrame(
        {
            "time_s": t,
            "motor_speed_rpm": np.linspace(500.0, 6000.0, t.size),
            "motor_torque_nm": 100.0 * np.sin(t / 5.0),
        }
    )


def _cell(emap, speed_rpm: float, torque_nm: float) -> float:
    i = np.searchsorted(emap.speed_edges_rpm, speed_rpm, side="right") - 1
    j = np.searchsorted(emap.torque_edges_nm, torque_nm, side="right") - 1
    return float(emap.efficiency[i, j])


def test_efficiency_map_is_the_analysed_vehicles_motor(tmp_path):
    from rigval.analysis.pipeline import analyze_frames
    from rigval.analysis.reports import write_reports
    from rigval.analysis.reports.rrd_report import map_rgb
    from rigval.sims import motor as sim_motor
    from rigval.sims.vehicle import load_vehicle

    shipped = load_vehicle(SHIPPED_TOML)
    other = load_vehicle(vehicle_file(tmp_path, "my_car.toml", **OTHER_MOTOR))
    results = {}
    for name, vehicle in (("shipped", shipped), ("other", other)):
        results[name] = analyze_frames(_motor_trace(), vehicle=vehicle)
        write_reports(results[name], tmp_path / name, formats=("json", "rrd"))
    maps = {name: r.operating_points.efficiency_map for name, r in results.items()}
    assert maps["other"].source == "rigval.sims.motor"
    # 4000 rpm, 150 Nm: inside the 80 kW envelope (191 Nm), outside the 50 kW one (119 Nm)
    assert np.isnan(_cell(maps["other"], 4000.0, 150.0))
    assert np.isfinite(_cell(maps["shipped"], 4000.0, 150.0))
    # a cell inside both envelopes holds each motor's own efficiency at the cell centre
    e = maps["other"]
    i = np.searchsorted(e.speed_edges_rpm, 5000.0, side="right") - 1
    j = np.searchsorted(e.torque_edges_nm, 50.0, side="right") - 1
    n_c = (e.speed_edges_rpm[i] + e.speed_edges_rpm[i + 1]) / 2
    t_c = (e.torque_edges_nm[j] + e.torque_edges_nm[j + 1]) / 2
    for name, vehicle in (("shipped", shipped), ("other", other)):
        want = float(sim_motor.efficiency(n_c, t_c, vehicle.motor))
        assert _cell(maps[name], 5000.0, 50.0) == pytest.approx(want, rel=1e-12)
    assert _cell(maps["other"], 5000.0, 50.0) != pytest.approx(_cell(maps["shipped"], 5000.0, 50.0))
    # the mean efficiency in report.json and the map in report.rrd follow the vehicle too
    mean = {
        n: r.report["operating_points"]["rig"]["mean_efficiency_time"] for n, r in results.items()
    }
    assert mean["other"] != pytest.approx(mean["shipped"], rel=1e-3)
    images = {name: rrd_efficiency_map(tmp_path / name / "report.rrd") for name in results}
    for name in results:
        np.testing.assert_array_equal(images[name], map_rgb(maps[name]).ravel())
    assert not np.array_equal(images["other"], images["shipped"])


def test_a_broken_motor_map_is_an_error_not_another_map(tmp_path):
    from rigval.analysis.pipeline import analyze_frames
    from rigval.sims.vehicle import load_vehicle

    (tmp_path / "bad_map.csv").write_text("speed_rpm,torque_nm,efficiency\n0,0,zero\n")
    vehicle = load_vehicle(vehicle_file(tmp_path, "v.toml", model='"table"', table='"bad_map.csv"'))
    with pytest.raises(RigvalError, match="bad_map.csv: line 2, column efficiency"):
        analyze_frames(_motor_trace(), vehicle=vehicle)


def test_without_a_vehicle_the_map_is_the_recorded_efficiency_per_cell():
    t = np.arange(0, 4.0, 1.0)
    aligned = pd.DataFrame(
        {
            "time_s": t,
            "rig.motor_speed_rpm": [1000.0, 1100.0, 1200.0, 4000.0],
            "rig.motor_torque_nm": [100.0, 101.0, 102.0, -50.0],
            "rig.motor_efficiency": [0.90, 0.80, 0.70, 0.85],
        }
    )
    emap = operating_points(aligned).efficiency_map
    assert emap.source == "recorded rig motor_efficiency"
    assert _cell(emap, 1000.0, 100.0) == pytest.approx(0.80)  # three samples in one cell
    assert _cell(emap, 4000.0, -50.0) == pytest.approx(0.85)
    assert np.isfinite(emap.efficiency).sum() == 2
    no_eta = operating_points(aligned.drop(columns="rig.motor_efficiency")).efficiency_map
    assert no_eta.efficiency is None and no_eta.source == "none"
