"""Full-throttle acceleration against the closed form and the paper's 0-100 figures."""

import math

import pytest

from rigval.sims.accel import accel_time_s
from rigval.sims.shift_schedule import general_schedule
from tests.sims.reference_car import reference_car

VEH = reference_car()  # fixed MODEL-NOTES values: the shipped file is calibrated


def test_constant_torque_phase_matches_closed_form():
    # gear 1 below base speed: dv/dt = A - B v^2, t(v) = atanh(v / sqrt(A/B)) / sqrt(A B)
    r, m, d = 0.3217 * 0.97, 1780.0, 1.08
    a = (255 * 8.45 * 0.9 / r - m * 9.81 * 0.013) / (d * m)
    b = 0.5 * 1.2 * 0.31 * 2.26 / (d * m)
    v = 30 / 3.6
    t_hand = math.atanh(v / math.sqrt(a / b)) / math.sqrt(a * b)
    t_sim = accel_time_s(VEH, "general", end_kmh=30.0, dt_s=0.001)["t_0_30_s"]
    assert t_sim == pytest.approx(t_hand, abs=2e-3)


def test_general_0_100_near_paper_and_dynamic_like_shift_faster():
    general = accel_time_s(VEH, "general")
    assert general["t_0_100_s"] == pytest.approx(13.78, abs=0.15)  # paper sec 5
    late = accel_time_s(VEH, general_schedule(VEH, 60.0))  # ~ the gear-1/2 acceleration crossing
    assert late["t_0_100_s"] < general["t_0_100_s"]
    assert late["t_0_100_s"] == pytest.approx(13.30, abs=0.15)  # paper: dynamic schedule
