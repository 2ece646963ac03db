"""The compiled run against hand calculations, tracking of NEDC/UDDS, and the result shape."""

import dataclasses as dc
import math

import numpy as np
import pandas as pd
import pytest

from rigval.base.errors import RigvalError
from rigval.base.signals import SIM_RESULT_COLUMNS
from rigval.sims import dynamics, motor
from rigval.sims.cycles import Cycle, load_cycle
from rigval.sims.simulate import iter_simulation, simulate
from tests.sims.reference_car import reference_car

VEH = reference_car()  # fixed MODEL-NOTES values: the shipped file is calibrated


def _steady(kmh: float, seconds: float = 40.0) -> Cycle:
    v = kmh / 3.6
    return Cycle("steady", np.array([0.0, seconds]), np.array([v, v]))


def _with(vehicle, section: str, **changes):
    return dc.replace(vehicle, **{section: dc.replace(getattr(vehicle, section), **changes)})


def test_road_load_power_at_steady_speed_hand_calc():
    v = 60 / 3.6
    f_hand = 1780 * 9.81 * 0.013 + 0.5 * 1.2 * 0.31 * 2.26 * v**2  # 227.0 + 116.7 N
    assert dynamics.road_load_force_n(VEH, v) == pytest.approx(f_hand)
    assert f_hand * v == pytest.approx(5728.0, rel=1e-3)  # W


def test_steady_cruise_matches_hand_calc():
    v = 60 / 3.6
    res = simulate(VEH, _steady(60.0), "general")
    last = res.frame.iloc[-1]
    f_rl = 1780 * 9.81 * 0.013 + 0.5 * 1.2 * 0.31 * 2.26 * v**2
    r = 0.3217 * 0.97
    assert last.gear == 2
    assert last.vehicle_speed_kmh == pytest.approx(60.0, abs=1e-3)
    n_rpm = v / r * 5.36 * 60 / (2 * math.pi)
    assert last.motor_speed_rpm == pytest.approx(n_rpm, rel=1e-4)
    torque = f_rl * r / (5.36 * 0.90)
    assert last.motor_torque_nm == pytest.approx(torque, rel=2e-3)
    c = motor.parametric_coefficients(VEH.motor.efficiency)
    w = n_rpm * 2 * math.pi / 60
    loss = c[0] + c[1] * w + c[2] * w**3 + c[3] * torque**2
    p_dc = (w * torque + loss) / 0.95 + 300.0
    assert last.dc_power_kw * 1e3 == pytest.approx(p_dc, rel=3e-3)
    assert last.motor_efficiency == pytest.approx(w * torque / (w * torque + loss), rel=1e-3)
    assert last.dc_voltage_v * last.dc_current_a == pytest.approx(last.dc_power_kw * 1e3)


def test_grade_adds_m_g_sin_alpha():
    flat = simulate(VEH, _steady(60.0), "general").frame.iloc[-1]
    hill = simulate(VEH, _steady(60.0), "general", grade_pct=3.0).frame.iloc[-1]
    a = math.atan(0.03)
    extra = 1780 * 9.81 * (math.sin(a) + 0.013 * (math.cos(a) - 1))
    r = 0.3217 * 0.97
    assert hill.motor_torque_nm - flat.motor_torque_nm == pytest.approx(extra * r / (5.36 * 0.9), rel=3e-3)


def test_frame_columns_output_rate_and_soc_consistency():
    res = simulate(VEH, "nedc", "general", output_dt_s=0.1)
    f = res.frame
    assert tuple(f.columns) == SIM_RESULT_COLUMNS
    assert len(f) == 11801 and f.time_s.iloc[1] == pytest.approx(0.1)
    assert f.gear.dtype == np.int64 and set(f.gear.unique()) == {1, 2}
    charge_ah = np.trapezoid(f.dc_current_a, f.time_s) / 3600  # no regen: eta_c never applies
    assert 95.0 - res.summary["soc_end_pct"] == pytest.approx(100 * charge_ah / 66.0, rel=2e-3)
    assert f.distance_km.iloc[-1] == pytest.approx(11.007, rel=3e-3)
    eta = motor.parametric_efficiency(f.motor_speed_rpm, f.motor_torque_nm,
                                      motor.parametric_coefficients(VEH.motor.efficiency))
    np.testing.assert_allclose(f.motor_efficiency, eta, atol=1e-9)


@pytest.mark.parametrize("name", ["nedc", "udds"])
def test_driver_tracks_cycle_within_2_kmh(name):
    s = simulate(VEH, name, "general").summary
    assert s["max_speed_error_kmh"] < 2.0
    assert s["rmsse_kmh"] < 0.5
    assert s["distance_km"] == pytest.approx(load_cycle(name).distance_km, rel=3e-3)


def test_nedc_summary_is_plausible():
    s = simulate(VEH, "nedc", "general").summary
    assert 150 <= s["consumption_wh_per_km"] <= 200
    assert 105 <= s["range_km"] <= 125
    assert s["range_km"] == pytest.approx(s["distance_km"] * 85 / (95 - s["soc_end_pct"]))
    assert s["upshifts"] == s["downshifts"] > 0


def test_regen_stays_within_generating_envelope_and_limit():
    car = _with(VEH, "regen", brake_share=1.0, max_power_kw=20.0)
    res = simulate(car, "udds", "general")
    f = res.frame
    gen = f.motor_torque_nm < 0
    assert gen.any() and res.summary["regen_wheel_kwh"] > 0 and res.summary["friction_brake_kwh"] > 0
    floor = motor.min_torque_nm(f.motor_speed_rpm, VEH.motor)
    assert (f.motor_torque_nm >= floor - 1e-9).all()
    w = f.motor_speed_rpm * 2 * math.pi / 60
    assert (-f.motor_torque_nm[gen] * w[gen] <= 20e3 + 1e-6).all()
    assert (f.vehicle_speed_kmh[gen] >= VEH.regen.fade_end_kmh).all()
    plain = simulate(VEH, "udds", "general")
    assert (plain.frame.motor_torque_nm >= 0).all()  # shipped car: brake_share 0
    assert res.summary["consumption_wh_per_km"] < plain.summary["consumption_wh_per_km"]
    assert f.dc_current_a.min() < 0 and res.summary["dc_charge_kwh"] > 0


def test_table_model_close_to_parametric():
    eff = dc.replace(VEH.motor.efficiency, model="table")
    car = _with(VEH, "motor", efficiency=eff)
    a = simulate(VEH, "nedc", "general").summary["consumption_wh_per_km"]
    b = simulate(car, "nedc", "general").summary["consumption_wh_per_km"]
    assert b == pytest.approx(a, rel=0.02)


def test_torque_interruption_zeroes_torque_during_shift():
    car = _with(VEH, "transmission", torque_interruption=True, shift_duration_s=0.5)
    f = simulate(car, "nedc", "general").frame
    change = np.flatnonzero(np.diff(f.gear.to_numpy()) > 0)[0]
    window = f.iloc[change - 40: change + 1]
    assert (window.motor_torque_nm == 0).all()


def test_bad_step_settings_are_user_errors():
    with pytest.raises(RigvalError, match="dt"):
        simulate(VEH, "nedc", dt_s=0.0)
    with pytest.raises(RigvalError, match="whole multiple"):
        simulate(VEH, "nedc", dt_s=0.01, output_dt_s=0.015)
    with pytest.raises(RigvalError, match="soc0_pct"):
        simulate(VEH, "nedc", soc0_pct=99.0)


def test_a_run_ends_where_the_soc_reaches_its_floor():
    """The pack never gives what its window lacks: the run stops at soc_min_pct, and the
    range is the distance driven to there (not an extrapolation)."""
    ba = VEH.battery
    one = simulate(VEH, "udds", "economic", soc0_pct=ba.soc_max_pct)
    per_cycle_pct = ba.soc_max_pct - one.summary["soc_end_pct"]
    times = int((ba.soc_max_pct - ba.soc_min_pct) / per_cycle_pct) + 2  # runs past the floor
    cycle = load_cycle("udds", repeats=times)
    run = simulate(VEH, cycle, "economic", output_dt_s=1.0, soc0_pct=ba.soc_max_pct)
    s = run.summary
    assert s["soc_floor_reached"] is True
    assert s["soc_end_pct"] == ba.soc_min_pct
    assert s["range_km"] == s["soc_floor_distance_km"] == s["distance_km"]
    assert s["distance_km"] < cycle.distance_km - 1.0
    assert run.frame["time_s"].iloc[-1] <= s["soc_floor_time_s"] < cycle.duration_s
    assert run.frame["soc_pct"].min() >= ba.soc_min_pct
    # near one cycle's extrapolation over the window, and below it: the pack's voltage falls
    # and its resistance rises as it empties, so each km costs more SOC at the end
    assert 0.9 * one.summary["range_km"] < s["range_km"] < one.summary["range_km"]


def test_a_run_that_keeps_its_soc_window_reports_no_floor():
    s = simulate(VEH, "nedc", "economic").summary
    assert s["soc_floor_reached"] is False
    assert s["soc_floor_time_s"] is None and s["soc_floor_distance_km"] is None
    assert s["range_km"] > s["distance_km"]


@pytest.mark.parametrize("repeats", [0, -1, 1.5, True, "2"])
def test_cycle_repeats_must_be_a_whole_number(repeats):
    with pytest.raises(RigvalError, match="cycle repeats must be a whole number"):
        load_cycle("nedc", repeats=repeats)


@pytest.mark.parametrize("chunk_steps", [1, 7, 770, 1000, 9999])
def test_a_run_in_chunks_of_steps_is_bit_identical(monkeypatch, chunk_steps):
    """The loop carries its state from chunk to chunk: preparing the inputs a chunk at a
    time (memory) changes no bit of the trace or the summary, up to the SOC floor too, and
    at the step rate where the run's last step would be a chunk of its own (13000 steps in
    chunks of 1 or 1000: the last row is kept)."""
    from rigval.sims import simulate as sim_module

    ba = VEH.battery
    cycle = Cycle("bursts", np.array([0.0, 20.0, 60.0, 80.0, 130.0]),
                  np.array([0.0, 25.0, 25.0, 0.0, 0.0]), np.array([0.0, 0.0, 3.0, 3.0, 0.0]))
    runs = {"ends": dict(output_dt_s=0.03), "floor": dict(soc0_pct=ba.soc_min_pct + 0.02),
            "steps": dict()}
    whole = {k: simulate(VEH, cycle, "economic", **kw) for k, kw in runs.items()}
    assert whole["floor"].summary["soc_floor_reached"] and not whole["ends"].summary[
        "soc_floor_reached"]
    monkeypatch.setattr(sim_module, "CHUNK_STEPS", chunk_steps)
    for key, kw in runs.items():
        part = simulate(VEH, cycle, "economic", **kw)
        assert part.summary == whole[key].summary
        np.testing.assert_array_equal(part.frame.to_numpy(), whole[key].frame.to_numpy())


def test_iter_simulation_streams_the_run_chunk_by_chunk():
    """The chunks (at most chunk_steps rows, the last one may take the run's last step
    too), then the summary: joined, simulate's frame bit for bit; bad arguments raise at
    the call, before any step."""
    cycle = Cycle("bursts", np.array([0.0, 20.0, 60.0, 80.0, 130.0]),
                  np.array([0.0, 25.0, 25.0, 0.0, 0.0]), np.array([0.0, 0.0, 3.0, 3.0, 0.0]))
    whole = simulate(VEH, cycle, "economic")
    *chunks, summary = iter_simulation(VEH, cycle, "economic", chunk_steps=999)
    assert len(chunks) == 14 and max(len(c) for c in chunks) <= 1000
    assert summary == whole.summary
    joined = pd.concat(chunks, ignore_index=True)
    assert list(joined.columns) == list(whole.frame.columns)
    assert (joined.dtypes == whole.frame.dtypes).all()
    np.testing.assert_array_equal(joined.to_numpy(), whole.frame.to_numpy())
    with pytest.raises(RigvalError, match="dt_s must be"):
        iter_simulation(VEH, cycle, "economic", dt_s=0.0)
    with pytest.raises(RigvalError, match="chunk_steps must be >= 1"):
        iter_simulation(VEH, cycle, "economic", chunk_steps=0)
