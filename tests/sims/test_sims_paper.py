"""`rigval paper --json` with the stored calibration reproduces the paper's targets."""

import contextlib
import io
import json

import numpy as np
import pytest

from rigval.cli.main import main
from rigval.sims.cycles import load_cycle
from rigval.sims.paper import KNOWN_UNREACHABLE, PAPER_ACCEL_S, PAPER_RANGE_KM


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


def test_repeat_cycle_keeps_the_shape_and_multiplies_distance():
    c = load_cycle("nedc")
    r = c.repeated(3)
    assert load_cycle("nedc", repeats=3).speed_mps.tolist() == r.speed_mps.tolist()
    assert r.duration_s == pytest.approx(3 * c.duration_s)
    assert r.distance_km == pytest.approx(3 * c.distance_km, rel=1e-12)
    np.testing.assert_array_equal(r.speed_at(c.time_s + 2 * c.duration_s), c.speed_mps)
