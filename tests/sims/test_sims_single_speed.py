"""One-gear and N-speed vehicles: the `none` schedule, its default for one gear, one-line
errors for a schedule the vehicle has too few gears for."""

import json

import numpy as np
import pytest

from rigval.base.constants import KMH_PER_MPS, RPM_PER_RAD_S
from rigval.base.errors import RigvalError
from rigval.cli.main import main
from rigval.sims.dynamics import acceleration_m_s2
from rigval.sims.shift_schedule import default_schedule, general_schedule, resolve_schedule
from rigval.sims.simulate import simulate
from rigval.sims.vehicle import load_vehicle
from tests.sims.geared_car import one_speed_toml, three_speed_toml


@pytest.fixture(scope="module")
def one_toml(tmp_path_factory):
    return one_speed_toml(tmp_path_factory.mktemp("one") / "one.toml")


@pytest.fixture(scope="module")
def one_car(one_toml):
    return load_vehicle(one_toml)


def test_one_gear_car_simulates_with_no_schedule_and_never_shifts(one_car):
    res = simulate(one_car, "nedc", output_dt_s=0.1)
    s, f = res.summary, res.frame
    assert s["schedule"] == "none" and s["vehicle"] == "c70gb-one"
    assert s["upshifts"] == s["downshifts"] == 0
    assert set(f["gear"]) == {1}
    assert s["max_speed_error_kmh"] < 2.0
    assert s["distance_km"] == pytest.approx(s["target_distance_km"], rel=0.005)
    # the motor turns at the one ratio: n = v / r x 8.193 (rpm)
    want = f["vehicle_speed_kmh"] / KMH_PER_MPS / one_car.wheel_radius_m * 8.193 * RPM_PER_RAD_S
    np.testing.assert_allclose(f["motor_speed_rpm"], want, rtol=1e-12, atol=1e-9)


def test_none_is_the_one_gear_default_and_has_no_lines(one_car):
    assert default_schedule(one_car) == default_schedule(one_car, "economic") == "none"
    assert default_schedule(load_vehicle()) == "general"
    assert default_schedule(load_vehicle(), "economic") == "economic"
    none = resolve_schedule(None, one_car)
    assert (none.name, none.n_gears, none.upshift, none.downshift) == ("none", 1, (), ())
    compiled = none.compiled()
    for values in compiled[0:2] + compiled[3:5]:
        assert values.dtype == np.float64 and values.size == 0
    for offsets in (compiled.up_offsets, compiled.down_offsets):
        assert offsets.dtype == np.int64 and offsets.tolist() == [0]


def test_a_schedule_needing_more_gears_is_a_one_line_error(one_car):
    for name in ("general", "dynamic", "economic", "regen"):
        with pytest.raises(RigvalError) as err:
            resolve_schedule(name, one_car)
        assert str(err.value) == (f"schedule {name!r} needs a vehicle with 2 gears or more; "
                                  "vehicle 'c70gb-one' (one.toml) has 1 gear")
    with pytest.raises(RigvalError, match="schedule 'general' needs a vehicle with 2 gears"):
        general_schedule(one_car)  # also when built directly
    with pytest.raises(RigvalError, match=r"^schedule 'none' needs a vehicle with 1 gear; "
                                          r"vehicle 'c70gb' \(c70gb.toml\) has 2 gears$"):
        resolve_schedule("none", load_vehicle())


@pytest.mark.parametrize("argv, schedule", [
    (["--schedule", "dynamic"], "dynamic"),
    (["--schedule", "economic"], "economic"),
    (["--schedule", "general"], "general"),
    (["--braking-schedule", "regen"], "regen"),
])
def test_sim_cli_too_few_gears_exits_2_with_one_line(one_toml, capsys, argv, schedule):
    assert main(["sim", "--vehicle", str(one_toml), *argv]) == 2
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert err == (f"rigval sim: error: schedule {schedule!r} needs a vehicle with 2 gears or "
                   "more; vehicle 'c70gb-one' (one.toml) has 1 gear")
    assert cap.out == ""


def test_schedule_file_for_two_gears_on_one_gear_car_names_both(one_toml, tmp_path, capsys):
    sched = tmp_path / "late.toml"
    sched.write_text('name = "late"\nkind = "speed-only"\n[[pair]]\nfrom_gear = 1\n'
                     'up = [[55, 0], [55, 1]]\ndown = [[45, 0], [45, 1]]\n')
    assert main(["sim", "--vehicle", str(one_toml), "--schedule", str(sched)]) == 2
    assert capsys.readouterr().err.strip() == (
        "rigval sim: error: schedule 'late' (lines for 2 gears) needs a vehicle with 2 gears; "
        "vehicle 'c70gb-one' (one.toml) has 1 gear")


def test_sim_and_accel_cli_default_to_none_for_one_gear(one_toml, one_car, capsys):
    assert main(["sim", "--vehicle", str(one_toml), "--cycle", "udds", "--dt", "0.05",
                 "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["schedule"], s["upshifts"], s["downshifts"]) == ("none", 0, 0)
    assert main(["accel", "--vehicle", str(one_toml), "--json"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert (a["schedule"], a["upshifts"], a["first_upshift_done_kmh"]) == ("none", 0, None)
    # one gear, no shift: the 0-100 time is the integral of dv / a(v) on the full-throttle
    # acceleration curve (the numpy reference of the loop's equations)
    v = np.linspace(0.0, 100.0 / KMH_PER_MPS, 200_001)
    want = np.trapezoid(1.0 / acceleration_m_s2(one_car, v, 1.0, 1), v)
    assert a["t_0_100_s"] == pytest.approx(want, rel=1e-3)


def test_three_speed_car_shifts_through_its_gears_with_the_general_schedule(tmp_path):
    car = load_vehicle(three_speed_toml(tmp_path / "three.toml"))
    assert default_schedule(car) == "general"
    general = resolve_schedule(None, car)
    v1 = car.transmission.general_upshift_kmh
    assert [ln.speed_kmh[0] for ln in general.upshift] == pytest.approx([v1, v1 * 12.0 / 8.45])
    res = simulate(car, "hwfet", output_dt_s=0.1)
    assert set(res.frame["gear"]) == {1, 2, 3}
    assert res.summary["upshifts"] == res.summary["downshifts"] >= 2
    for name in ("dynamic", "economic"):
        assert resolve_schedule(name, car).n_gears == 3
