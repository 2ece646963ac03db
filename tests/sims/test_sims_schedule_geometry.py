"""Dynamic and economic schedule geometry against hand-checkable cases (paper secs 2-3)."""

import dataclasses as dc
import math

import numpy as np
import pytest

from rigval.base.errors import RigvalError
from rigval.sims import shift_schedule as ss
from rigval.sims.dynamic_schedule import (
    acceleration_m_s2,
    check_speed_range,
    dynamic_crossings,
    dynamic_schedule,
    first_sign_changes,
    gear_max_speed_kmh,
    wheel_force_n,
)
from rigval.sims.economic_schedule import (
    economic_crossing,
    economic_crossings,
    economic_schedule,
    gear_efficiency,
    gear_throttle,
    pair_crossings,
)
from rigval.sims.motor import MotorMap, save_motor_map
from rigval.sims.simulate import simulate
from rigval.sims.vehicle import load_vehicle

VEH = load_vehicle()


def _with(vehicle, **transmission):
    return dc.replace(vehicle, transmission=dc.replace(vehicle.transmission, **transmission))


def _corner_kmh(vehicle, gear):
    """Vehicle speed at the motor's corner (peak torque meets peak power) in `gear`."""
    m = vehicle.motor
    omega = m.peak_power_kw * 1e3 / m.peak_torque_nm
    return omega * vehicle.wheel_radius_m / vehicle.transmission.ratios[gear - 1] * 3.6


def test_equal_delta_full_throttle_crossing_is_where_wheel_forces_become_equal():
    car = _with(VEH, rotating_mass_factors=(1.05, 1.05))
    (c,) = dynamic_crossings(car, (1.0,))
    # gear 2 leaves its constant-torque region at its corner; above it both gears are at
    # constant power, so force (and acceleration) are equal from there on
    assert c.speed_kmh == pytest.approx(_corner_kmh(car, 2), abs=1e-6)
    f1, f2 = wheel_force_n(car, 1, c.speed_kmh, 1.0), wheel_force_n(car, 2, c.speed_kmh, 1.0)
    assert f1 == pytest.approx(f2, rel=1e-9)
    assert wheel_force_n(car, 1, c.speed_kmh - 1, 1.0) > wheel_force_n(car, 2, c.speed_kmh - 1, 1.0)


def test_full_throttle_crossing_solves_the_hand_cubic():
    # gear 1 at constant power, gear 2 at constant torque: d2 (P eta / v - R) = d1 (F2 - R),
    # R = m g f + k v^2  ->  (d1 - d2) k v^3 + ((d1 - d2) m g f - d1 F2) v + d2 P eta = 0
    car, (c,) = VEH, dynamic_crossings(VEH, (1.0,))
    d1, d2 = car.transmission.rotating_mass_factors
    rl, eta, r = car.road_load, car.transmission.efficiency, car.wheel_radius_m
    k = 0.5 * rl.air_density_kg_m3 * rl.drag_coefficient * rl.frontal_area_m2
    mgf = car.mass_kg * rl.gravity_m_s2 * rl.rolling_resistance
    f2 = car.motor.peak_torque_nm * car.transmission.ratios[1] * eta / r
    roots = np.roots([(d1 - d2) * k, 0.0, (d1 - d2) * mgf - d1 * f2,
                      d2 * car.motor.peak_power_kw * 1e3 * eta])
    v = [x.real * 3.6 for x in roots if abs(x.imag) < 1e-9
         and _corner_kmh(car, 1) < x.real * 3.6 < _corner_kmh(car, 2)]
    assert len(v) == 1 and c.speed_kmh == pytest.approx(v[0], abs=1e-6)
    a1, a2 = (acceleration_m_s2(car, g, c.speed_kmh, 1.0) for g in (1, 2))
    assert a1 == pytest.approx(a2, abs=1e-9)
    assert acceleration_m_s2(car, 1, c.speed_kmh - 0.5, 1.0) > acceleration_m_s2(car, 2, c.speed_kmh - 0.5, 1.0)
    assert acceleration_m_s2(car, 1, c.speed_kmh + 0.5, 1.0) < acceleration_m_s2(car, 2, c.speed_kmh + 0.5, 1.0)


def _constant_map_vehicle(tmp_path, eta=0.9):
    speed = np.array([0.0, 4500.0, 9000.0])
    torque = np.array([-255.0, 0.0, 255.0])
    path = tmp_path / "flat.csv"
    save_motor_map(MotorMap(speed, torque, np.full((3, 3), eta)), path)
    e = dc.replace(VEH.motor.efficiency, model="table", table_path=path)
    return dc.replace(VEH, motor=dc.replace(VEH.motor, efficiency=e))


def test_constant_efficiency_map_gives_no_economic_crossing_and_says_so(tmp_path):
    car = _constant_map_vehicle(tmp_path)
    c = economic_crossing(car, 1, 300.0)
    assert c.speed_kmh is None and "equal efficiency" in c.reason
    assert all(x.speed_kmh is None for x in economic_crossings(car))
    with pytest.raises(RigvalError, match="no economic shift point.*equal efficiency"):
        economic_schedule(car)


def test_economic_crossing_is_where_efficiencies_are_equal_and_throttles_match_the_torque():
    c = economic_crossing(VEH, 1, 150.0)
    assert c.speed_kmh is not None and not c.reason
    assert c.speed_kmh < _corner_kmh(VEH, 1)
    e1, e2 = (gear_efficiency(VEH, g, c.speed_kmh, 150.0) for g in (1, 2))
    assert e1 == pytest.approx(e2, abs=1e-9)
    assert gear_efficiency(VEH, 1, c.speed_kmh - 2, 150.0) > gear_efficiency(VEH, 2, c.speed_kmh - 2, 150.0)
    assert gear_efficiency(VEH, 1, c.speed_kmh + 2, 150.0) < gear_efficiency(VEH, 2, c.speed_kmh + 2, 150.0)
    # both gears below their corner: a = T0 / (i eta_T T_peak), a' = a i1 / i2 (Fig 5)
    i1, i2 = VEH.transmission.ratios
    a = 150.0 / (i1 * VEH.transmission.efficiency * VEH.motor.peak_torque_nm)
    assert c.throttle_low == pytest.approx(a) and c.throttle_high == pytest.approx(a * i1 / i2)
    assert gear_throttle(VEH, 2, c.speed_kmh, 150.0) == pytest.approx(c.throttle_high)


def test_torques_gear_two_cannot_match_are_reported_not_invented():
    s = economic_schedule(VEH)
    missing = s.params["no_crossing"]
    assert missing and all("no crossing" in m["reason"] or "cannot" in m["reason"] for m in missing)
    found = {round(c.key, 6) for c in economic_crossings(VEH) if c.speed_kmh is not None}
    assert not found & {round(m["output_torque_nm"], 6) for m in missing}
    assert len(s.upshift[0].speed_kmh) == len(found)


@pytest.mark.parametrize("build", [dynamic_schedule, economic_schedule], ids=["dynamic", "economic"])
def test_downshift_strictly_below_upshift_at_every_throttle(build):
    s = build(VEH)
    ss.validate(s, 2)
    check_speed_range(s, VEH)
    up, dn = s.upshift[0], s.downshift[0]
    if s.kind == "dynamic":  # same throttles, eq (2) ratio form
        np.testing.assert_allclose(dn.throttle, up.throttle)
        factor = 1 - 0.40 * (1 - 5.36 / 8.45)
        np.testing.assert_allclose(dn.speed_kmh, np.array(up.speed_kmh) * factor)
    for v, a in zip(up.speed_kmh, up.throttle, strict=True):
        assert dn.throttle_at(v) > a  # at the up-shift speed the down line needs more throttle
    assert max(up.speed_kmh) <= gear_max_speed_kmh(VEH, 1)


def test_dynamic_line_is_nearly_straight_as_the_paper_says():
    up = dynamic_schedule(VEH).upshift[0]
    v = np.array(up.speed_kmh)[np.array(up.throttle) >= 0.3]  # Fig 1: 30-100 % throttle
    assert v.max() - v.min() < 1.5 and v.min() > 55.0 and v.max() < _corner_kmh(VEH, 2)


def test_three_gear_vehicle_gets_adjacent_pairs_and_drives():
    car = _with(VEH, ratios=(12.0, 8.45, 5.36), rotating_mass_factors=(1.10, 1.08, 1.05))
    dyn, eco = dynamic_schedule(car), economic_schedule(car)
    assert dyn.n_gears == eco.n_gears == 3
    for c in dynamic_crossings(car, (1.0, 0.5)):
        a_lo = acceleration_m_s2(car, c.pair, c.speed_kmh, c.key)
        assert a_lo == pytest.approx(acceleration_m_s2(car, c.pair + 1, c.speed_kmh, c.key), abs=1e-9)
    assert min(dyn.upshift[1].speed_kmh) > max(dyn.upshift[0].speed_kmh)
    for c in economic_crossings(car):
        if c.speed_kmh is not None:
            e = [gear_efficiency(car, g, c.speed_kmh, c.key) for g in (c.pair, c.pair + 1)]
            assert e[0] == pytest.approx(e[1], abs=1e-9)
    r = simulate(car, "udds", eco, dt_s=0.05)
    assert set(r.frame["gear"].unique()) == {1, 2, 3}
    assert r.summary["rmsse_kmh"] < 1.0


def test_speed_range_check_rejects_a_line_beyond_the_motor_limit():
    v_max = gear_max_speed_kmh(VEH, 1)
    bad = ss.speed_only_schedule([v_max + 5.0], [v_max - 5.0], "too-fast")
    with pytest.raises(RigvalError, match="above gear 1's motor limit"):
        check_speed_range(bad, VEH)
    assert math.isfinite(v_max) and v_max == pytest.approx(125.4, abs=0.2)


def test_first_sign_changes_refines_every_row_at_once_to_the_zero_or_the_touch_point():
    roots = np.array([1.3, 2.1, np.nan, 0.7])

    def f(v):  # row 0 and 3 cross zero, row 1 touches it (flat 0 beyond), row 2 never falls
        v = np.asarray(v, float)
        rows = np.arange(4).reshape((4,) + (1,) * (v.ndim - 1))
        return np.select([rows == 0, rows == 1, rows == 2],
                         [roots[0] - v, np.maximum(roots[1] - v, 0.0), v], 0.5 * (roots[3] - v))

    x = np.arange(0.25, 3.01, 0.25)
    values = f(x[None, :])
    values[3, x > 1.0] = np.nan  # row 3's range ends at 1.0 km/h: no fall counted beyond it
    values[3, x < 0.5] = np.nan
    got = first_sign_changes(f, x, values, tol=1e-9)
    np.testing.assert_allclose(got[[0, 3]], roots[[0, 3]], rtol=0, atol=1e-15)
    assert roots[1] - 1e-9 <= got[1] <= roots[1] + 1e-15  # where f > tol ends
    assert np.isnan(got[2])


def test_all_torques_at_once_give_the_one_torque_crossings():
    torques = np.array([60.0, 150.0, 400.0, 2000.0, -150.0])
    together = pair_crossings(VEH, 1, torques)
    assert together == [economic_crossing(VEH, 1, t) for t in torques]
    assert together[1].speed_kmh is not None and together[3].speed_kmh is None
