"""`rigval paper --json` with the stored calibration reproduces the paper's targets, beside
the single-reducer baseline."""

import contextlib
import io
import json

import numpy as np
import pytest

from rigval.base.constants import KMH_PER_MPS
from rigval.cli.main import main
from rigval.sims.cycles import load_cycle
from rigval.sims.dynamics import acceleration_m_s2
from rigval.sims.paper import KNOWN_UNREACHABLE, PAPER_ACCEL_S, PAPER_RANGE_KM, single_reducer
from rigval.sims.shift_schedule import resolve_schedule
from rigval.sims.vehicle import load_vehicle
from tests.sims.geared_car import one_speed_toml


@pytest.fixture(scope="module")
def paper():
    """`rigval paper --json`, run in this process (a subprocess costs seconds of imports)."""
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["paper", "--json"]) == 0
    return json.loads(printed.getvalue())


@pytest.mark.slow
def test_json_layout_and_relative_errors(paper):
    for key in ("accel_s", "nedc_range_km", "udds_range_km"):
        assert set(paper[key]) == {"dynamic", "economic", "general"}
        for row in paper[key].values():
            assert set(row) == {"ours", "paper", "rel_err"}
            assert row["rel_err"] == pytest.approx(row["ours"] / row["paper"] - 1, abs=1e-12)
    assert {k: v["paper"] for k, v in paper["accel_s"].items()} == PAPER_ACCEL_S
    assert {k: v["paper"] for k, v in paper["udds_range_km"].items()} == PAPER_RANGE_KM["udds"]
    assert isinstance(paper["nedc_economic_upshifts"], int)
    assert isinstance(paper["nedc_economic_downshifts"], int)
    assert isinstance(paper["first_upshift_kmh"], float)


@pytest.mark.slow
def test_stored_calibration_meets_every_reachable_target(paper):
    failed = {k for k, ok in paper["checks"].items() if not ok}
    assert failed <= set(KNOWN_UNREACHABLE), failed - set(KNOWN_UNREACHABLE)
    assert paper["checks"]["accel order dynamic < economic < general"]
    assert paper["checks"]["nedc range order economic > general > dynamic"]
    assert paper["checks"]["udds range order economic > general > dynamic"]


@pytest.mark.slow
def test_braking_schedule_is_reported_and_never_costs_range(paper):
    for block in ("regen_schedule", "regen_schedule_blended_car"):
        if block in paper:
            for c in ("nedc", "udds"):
                assert paper[block][c]["with_km"] >= paper[block][c]["without_km"] - 0.05


@pytest.mark.slow
def test_single_reducer_baseline_sits_beside_the_two_speed_schedules(paper):
    """The C70GB with one ratio, its top gear's 5.36 (Table 1): slower to 100 km/h than
    every two-speed schedule (its launch torque at the wheel is 5.36 / 8.45 of gear 1's),
    with a range of the same order (docs/model.md, "The single-reducer baseline")."""
    single = paper["single_reducer"]
    assert (single["ratio"], single["schedule"]) == (5.36, "none")
    assert single["motor_max_speed_kmh"] == pytest.approx(197.53, abs=0.01)
    accel = {k: v["ours"] for k, v in paper["accel_s"].items()}
    assert single["accel_s"] > max(accel.values()) + 1.0
    for c in ("nedc", "udds"):
        ranges = [v["ours"] for v in paper[f"{c}_range_km"].values()]
        assert 0.9 * min(ranges) < single[f"{c}_range_km"] < 1.1 * max(ranges)


def test_repeat_cycle_keeps_the_shape_and_multiplies_distance():
    c = load_cycle("nedc")
    r = c.repeated(3)
    assert load_cycle("nedc", repeats=3).speed_mps.tolist() == r.speed_mps.tolist()
    assert r.duration_s == pytest.approx(3 * c.duration_s)
    assert r.distance_km == pytest.approx(3 * c.distance_km, rel=1e-12)
    np.testing.assert_array_equal(r.speed_at(c.time_s + 2 * c.duration_s), c.speed_mps)


def test_single_reducer_baseline_is_the_top_gear_by_hand():
    car = load_vehicle()
    one = single_reducer(car)
    # Table 1: 8.45 / 5.36; the baseline keeps the top gear, 5.36, and its calibrated delta
    assert one.transmission.ratios == (5.36,)
    assert one.transmission.rotating_mass_factors == car.transmission.rotating_mass_factors[1:]
    assert one.transmission.n_gears == 1 and resolve_schedule(None, one).name == "none"
    # 9000 rpm through 5.36 on 0.97 x 0.3217 m: 9000 x 2 pi / 60 / 5.36 x 0.31205 x 3.6
    assert 9000 * 2 * np.pi / 60 / 5.36 * 0.97 * 0.3217 * 3.6 == pytest.approx(197.53, abs=0.01)
    # the two-speed car's top speed is in its 2nd gear, power-limited below 197.5 km/h, so
    # the single reducer keeps it: the same full-throttle balance speed
    v = np.linspace(1.0, 60.0, 59_001)
    top = [v[acceleration_m_s2(c, v, 1.0, g) > 0][-1] * KMH_PER_MPS for c, g in ((car, 2), (one, 1))]
    assert top[0] == top[1] and 180.0 < top[0] < 197.5


def test_paper_refuses_a_one_gear_vehicle_in_one_line(tmp_path, capsys):
    assert main(["paper", "--vehicle", str(one_speed_toml(tmp_path / "one.toml"))]) == 2
    assert capsys.readouterr().err.strip() == (
        "rigval paper: error: the paper's shift-schedule comparison needs a vehicle with 2 "
        "gears or more; vehicle 'c70gb-one' (one.toml) has 1 gear")
