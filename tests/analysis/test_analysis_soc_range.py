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
