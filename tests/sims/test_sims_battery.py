"""Rint pack: OCV/R vs SOC, current from power, coulomb counting, thermal, vs hand calcs."""

import math

import numpy as np
import pytest

from rigval.sims import battery as b
from rigval.sims.vehicle import load_vehicle

BAT = load_vehicle().battery


def test_pack_ocv_and_resistance_scale_with_cells():
    assert b.pack_ocv_v(60.0, BAT) == pytest.approx(104 * 3.616)
    assert b.pack_ocv_v(50.0, BAT) == pytest.approx(104 * (3.518 + 3.616) / 2)
    assert b.pack_resistance_ohm(60.0, BAT, False) == pytest.approx(104 * 0.00505 * 6 / 66)
    assert b.pack_resistance_ohm(60.0, BAT, True) == pytest.approx(104 * 0.00463 * 6 / 66)


def test_current_for_a_given_power():
    voc, r, p = 104 * 3.616, 104 * 0.00505 * 6 / 66, 30e3
    i = b.current_from_power_a(p, voc, r)
    assert (voc - i * r) * i == pytest.approx(p)  # terminal power is P
    assert i == pytest.approx((voc - math.sqrt(voc**2 - 4 * r * p)) / (2 * r))
    assert i == pytest.approx(80.60, abs=0.01)  # P/Voc = 79.77 A plus the I^2 R loss
    assert b.current_from_power_scalar(p, voc, r) == pytest.approx(i)
    i_chg = b.current_from_power_a(-30e3, voc, r)
    assert i_chg < 0 and (voc - i_chg * r) * i_chg == pytest.approx(-30e3)


def test_infeasible_power_is_capped_at_maximum_power_point():
    voc, r = 370.0, 0.05
    assert b.current_from_power_a(1e7, voc, r) == pytest.approx(voc / (2 * r))
    assert b.current_from_power_scalar(1e7, voc, r) == pytest.approx(voc / (2 * r))


def test_soc_after_a_known_charge():
    soc = 95.0
    for _ in range(360):  # 66 A for 360 s = 6.6 Ah = 10 % of 66 Ah
        soc = b.soc_step_pct(soc, 66.0, 1.0, 66.0, 0.99, 10.0, 95.0)
    assert soc == pytest.approx(85.0)
    for _ in range(100):  # charging 66 A for 100 s with eta_c 0.99
        soc = b.soc_step_pct(soc, -66.0, 1.0, 66.0, 0.99, 10.0, 95.0)
    assert soc == pytest.approx(85.0 + 100 * 0.99 * 66 * 100 / (3600 * 66))
    assert b.soc_step_pct(11.0, 1e5, 1.0, 66.0, 0.99, 10.0, 95.0) == 10.0
    assert b.soc_step_pct(94.0, -1e5, 1.0, 66.0, 0.99, 10.0, 95.0) == 95.0


def test_thermal_step_and_convection_switch():
    th = BAT.thermal
    t1 = b.cell_temp_step_c(30.0, 100.0, 0.001, 10.0, 1.3, 1000.0, 0.03, 25.0, 35.0, 4.0, 30.0)
    assert t1 == pytest.approx(30.0 + (100**2 * 0.001 - 4 * 0.03 * 5) * 10 / 1300)
    t2 = b.cell_temp_step_c(40.0, 0.0, 0.001, 10.0, 1.3, 1000.0, 0.03, 25.0, 35.0, 4.0, 30.0)
    assert t2 == pytest.approx(40.0 - 30 * 0.03 * 15 * 10 / 1300)  # forced above threshold
    h = b.convection_w_m2_k(np.array([30.0, 40.0]), th)
    np.testing.assert_allclose(h, [4.0, 30.0 * (th.forced_air_speed_mps / 5.0) ** 0.8])
