"""The braking (regeneration) schedule: generating-quadrant geometry and its use while braking."""

import dataclasses as dc

import pytest

from rigval.sims import shift_schedule as ss
from rigval.sims.economic_schedule import economic_crossings, gear_efficiency
from rigval.sims.regen_schedule import regen_schedule
from rigval.sims.simulate import simulate
from rigval.sims.vehicle import load_vehicle

VEH = load_vehicle()
REGEN_CAR = dc.replace(VEH, regen=dc.replace(VEH.regen, brake_share=0.6))


def test_generating_crossings_equalise_generating_efficiency():
    found = [c for c in economic_crossings(VEH, steps=8, generating=True) if c.speed_kmh]
    assert found and all(c.key < 0 for c in found)
    for c in found:
        e1, e2 = (gear_efficiency(VEH, g, c.speed_kmh, c.key) for g in (1, 2))
        assert e1 == pytest.approx(e2, abs=1e-9)
    s = regen_schedule(VEH)
    assert s.kind == "regen" and s.params["generating"]
    ss.validate(s, 2)


def test_braking_schedule_decides_only_while_braking():
    # a braking schedule that wants gear 1 below 110 km/h: every braking phase ends in gear 1
    low = ss.speed_only_schedule([120.0], [110.0], "brake-low")
    base = simulate(REGEN_CAR, "nedc", "economic", dt_s=0.05)
    forced = simulate(REGEN_CAR, "nedc", "economic", dt_s=0.05, braking_schedule=low)
    assert base.summary["braking_schedule"] is None
    assert forced.summary["braking_schedule"] == "brake-low"
    f, b = forced.frame, base.frame
    braking = (f["brake_pedal_pct"] > 0) & (b["brake_pedal_pct"] > 0)
    assert (b["gear"][braking] == 2).mean() > 0.3
    assert (f["gear"][braking] == 2).mean() < (b["gear"][braking] == 2).mean() / 3
    driving = (f["accel_pedal_pct"] > 20) & (f["vehicle_speed_kmh"] > 60)
    assert (f["gear"][driving] == 2).all()  # the driving schedule still up-shifts


def test_regen_schedule_by_name_runs():
    r = simulate(REGEN_CAR, "udds", "economic", dt_s=0.05, braking_schedule="regen")
    assert r.summary["braking_schedule"] == "regen" and r.summary["regen_wheel_kwh"] > 0
