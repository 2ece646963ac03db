"""Rig SOC (coulomb and energy counting) and range, against the paper's Table 3."""

import numpy as np
import pytest

from rigval.analysis.range_estimate import energy_range_km, extrapolated_range_km, usable_energy_kwh
from rigval.analysis.soc import (
    battery_rating,
    cumulative_integral,
    dc_energy_kwh,
    soc_from_current,
    soc_from_power,
)


def test_table3_nedc_range():
    # paper Table 3: NEDC on the rig, 93.7 -> 86.2 % over 11 km -> 124.66 km (11*85/7.5)
    assert extrapolated_range_km(11.0, 93.7, 86.2) == pytest.approx(124.66, abs=0.01)


def test_table3_udds_range():
    # paper Table 3: UDDS 95 -> 86.4 % -> 119.02 km; 12 km is the rounded distance,
    # 119.02 km corresponds to 12.042 km driven (12 km exactly gives 118.60 km).
    assert extrapolated_range_km(12.0, 95.0, 86.4) == pytest.approx(12 * 85 / 8.6)
    assert extrapolated_range_km(12.042, 95.0, 86.4) == pytest.approx(119.02, abs=0.01)


def test_range_needs_falling_soc():
    with pytest.raises(ValueError, match="SOC did not fall"):
        extrapolated_range_km(11.0, 90.0, 90.0)
    with pytest.raises(ValueError):
        energy_range_km(0.0, 11.0, 20.0)


def test_coulomb_counting_hand_case():
    # 66 A for one hour from 95 % -> 1/1 of 66 Ah -> -100 % ; use 6.6 A for 1 h -> -10 %
    t = np.linspace(0, 3600, 361)
    soc = soc_from_current(t, np.full_like(t, 6.6))
    assert soc[0] == 95.0
    assert soc[-1] == pytest.approx(85.0)


def test_energy_counting_hand_case():
    t = np.linspace(0, 1800, 181)
    soc = soc_from_power(t, np.full_like(t, 4.91), energy_kwh=24.55)  # 2.455 kWh = 10 %
    assert soc[-1] == pytest.approx(85.0)
    assert dc_energy_kwh(t, np.full_like(t, 4.91)) == pytest.approx(2.455)


def test_energy_range_and_usable_energy():
    assert usable_energy_kwh(24.55) == pytest.approx(20.8675)
    # 1.5 kWh over 11 km -> 136.4 Wh/km -> 20.8675 / 0.13636 = 153.03 km
    assert energy_range_km(1.5, 11.0, 20.8675) == pytest.approx(20.8675 * 11 / 1.5)


def test_integral_bridges_nan_and_rating_defaults():
    t = np.arange(5.0)
    y = np.array([1.0, 1.0, np.nan, 1.0, 1.0])
    assert cumulative_integral(t, y)[-1] == pytest.approx(4.0)
    r = battery_rating()
    assert (r.capacity_ah, r.energy_kwh, r.soc_min_pct, r.soc_max_pct) == (66.0, 24.55, 10.0, 95.0)


# One range formula over the vehicle's SOC window: window (20, 90) % is 70 points, so
# 10 km for 90 -> 80 % (10 points) extrapolates to 10 * 70 / 10 = 70 km, not the paper
# window's 10 * 85 / 10 = 85 km.
NARROW_WINDOW_PCT = (20.0, 90.0)


def test_one_range_formula_uses_the_given_soc_window():
    from rigval.sims.soc_window import soc_window_range_km

    assert soc_window_range_km(10.0, 90.0, 80.0, NARROW_WINDOW_PCT) == pytest.approx(70.0)
    assert soc_window_range_km(10.0, 80.0, 80.0, NARROW_WINDOW_PCT) is None
    assert extrapolated_range_km(10.0, 90.0, 80.0, soc_window_pct=NARROW_WINDOW_PCT) == \
        pytest.approx(70.0)
    assert extrapolated_range_km(10.0, 90.0, 80.0) == pytest.approx(85.0)


def test_simulated_range_in_the_reports_uses_the_report_window():
    import pandas as pd

    from rigval.analysis.reports.derived import range_vs_sim

    t = np.arange(0.0, 3601.0, 1.0)  # 10 km/h for 1 h: 10 km; SOC 90 -> 80 %
    aligned = pd.DataFrame({"time_s": t, "sim.vehicle_speed_kmh": np.full_like(t, 10.0),
                            "sim.soc_pct": np.linspace(90.0, 80.0, t.size)})
    report = {"range_km": 56.0, "soc": {"window_pct": list(NARROW_WINDOW_PCT)}}
    out = range_vs_sim(report, aligned)
    assert out["sim_range_km"] == pytest.approx(70.0)
    assert out["difference_pct"] == pytest.approx(25.0)  # (70 - 56) / 56
    assert range_vs_sim({"range_km": 56.0}, aligned)["sim_range_km"] == pytest.approx(85.0)


def test_simulator_summary_range_uses_the_vehicle_window(tmp_path):
    from rigval.sims.cycles import load_cycle
    from rigval.sims.simulate import simulate
    from rigval.sims.vehicle import load_vehicle
    from tests.analysis.vehicle_file import vehicle_file

    path = vehicle_file(tmp_path, "narrow.toml", soc_min_pct="20.0", soc_max_pct="90.0")
    s = simulate(load_vehicle(path), load_cycle("nedc"), "general", soc0_pct=90.0).summary
    assert not s["soc_floor_reached"]
    assert s["range_km"] == pytest.approx(s["distance_km"] * 70.0 / (90.0 - s["soc_end_pct"]))
