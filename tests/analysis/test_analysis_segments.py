"""Cycle repetitions and phases from the target trace; the end of a range test to depletion."""

import numpy as np
import pandas as pd
import pytest

from rigval.analysis import range_test
from rigval.analysis.pipeline import analyze_frames
from rigval.analysis.reports.criteria import Criterion, evaluate
from rigval.analysis.segments import cycle_template, find_segments
from rigval.sims.cycles import Cycle, load_cycle

DT = 0.1


def _repeated(name: str, times: int, pause_s: float, seed: int = 0):
    """The cycle's target `times` times with `pause_s` of standstill between, 0.3 km/h noise."""
    c = load_cycle(name)
    grid = np.arange(0, c.duration_s + DT / 2, DT)
    one = np.interp(grid, c.time_s, c.speed_kmh)
    gap = np.zeros(int(round(pause_s / DT)))
    parts = [one]
    for _ in range(times - 1):
        parts += [gap, one[1:]]
    v = np.concatenate(parts)
    v = np.clip(v + np.random.default_rng(seed).normal(0, 0.3, v.size), 0, None)
    return np.arange(v.size) * DT, v, c


def test_nedc_three_times_with_pauses_gives_three_repetitions_and_their_phases():
    t, v, c = _repeated("nedc", 3, pause_s=30.0)
    segs = find_segments(t, v, cycle_template(c))
    period = 1180.0 + 30.0  # the repetition k starts at k * (1180 + 30) s
    assert [s.repetition for s in segs] == [1, 2, 3]
    assert [s.cycle_start_s for s in segs] == pytest.approx([0.0, period, 2 * period], abs=0.15)
    assert segs[0].start_s == 0.0 and segs[-1].end_s == pytest.approx(t[-1])
    assert all(s.complete for s in segs)
    # the pause belongs to the earlier repetition: they tile the session
    assert [s.end_s for s in segs[:-1]] == pytest.approx([s.start_s for s in segs[1:]])
    names = [p[0] for p in segs[1].phases]
    assert names == ["ece15_1", "ece15_2", "ece15_3", "ece15_4", "eudc"]
    starts = [p[1] - segs[1].cycle_start_s for p in segs[1].phases]
    assert starts == pytest.approx([0, 195, 390, 585, 780], abs=0.15)
    assert segs[1].phases[-1][2] == pytest.approx(2 * period, abs=0.15)  # EUDC + the pause


def test_udds_phases_split_at_505_s():
    t, v, c = _repeated("udds", 2, pause_s=0.0)
    segs = find_segments(t, v, cycle_template(c))
    assert len(segs) == 2 and segs[1].cycle_start_s == pytest.approx(c.duration_s, abs=0.15)
    (n1, a1, b1), (n2, a2, b2) = segs[0].phases
    assert (n1, n2) == ("phase_1", "phase_2")
    assert (a1, b1, a2) == pytest.approx((0.0, 505.0, 505.0), abs=0.15)
    assert b2 == pytest.approx(segs[0].end_s)


def test_a_partial_last_repetition_starts_where_the_target_moves_again():
    t, v, c = _repeated("hwfet", 2, pause_s=20.0)
    cut = t < 765 + 20 + 300  # the second repetition stopped 300 s in
    segs = find_segments(t[cut], v[cut], cycle_template(c))
    assert len(segs) == 2 and segs[0].complete and not segs[1].complete
    assert segs[1].cycle_start_s == pytest.approx(785.0, abs=1.0)
    assert [p[0] for p in segs[1].phases] == ["hwfet"]


def test_one_repetition_is_the_whole_trace_and_user_cycles_take_their_phase_column():
    t, v, c = _repeated("nedc", 1, pause_s=0.0)
    (seg,) = find_segments(t[:5000], v[:5000], cycle_template(c))
    assert (seg.start_s, seg.end_s) == (0.0, pytest.approx(t[4999]))
    user = Cycle(
        "mine", np.arange(0.0, 61.0), np.r_[np.linspace(0, 10, 31), np.linspace(10, 0, 30)]
    )
    object.__setattr__(user, "phase", np.array(["up"] * 31 + ["down"] * 30))
    template = cycle_template(user)
    assert template.phases == (("up", 0.0), ("down", 31.0))
    plain = cycle_template(Cycle("mine", user.time_s, user.speed_mps))
    assert plain.phases == ()


def _range_rig(v_kmh: np.ndarray, target: np.ndarray, soc: np.ndarray) -> pd.DataFrame:
    t = np.arange(v_kmh.size) * DT
    return pd.DataFrame(
        {"time_s": t, "vehicle_speed_kmh": v_kmh, "target_speed_kmh": target, "soc_pct": soc}
    )


def test_depletion_ends_at_soc_min_with_the_distance_to_there():
    n = 6001  # 600 s at a steady 72 km/h = 20 m/s: 12 km
    v = np.full(n, 72.0)
    soc = np.linspace(30.0, 5.0, n)  # crosses 10 % at 80 % of the run: 480 s, 9.6 km
    r = analyze_frames(_range_rig(v, v, soc))
    rt = r.report["range_test"]
    assert rt["end_reason"] == "soc_min"
    assert rt["end_time_s"] == pytest.approx(480.0, abs=1e-6)
    assert rt["measured_range_km"] == pytest.approx(9.6, abs=1e-6)
    # figures stop there: distance and SOC are those at 480 s
    assert r.report["distance_km"] == pytest.approx(9.6, abs=1e-6)
    assert r.report["soc_end_pct"] == pytest.approx(10.0, abs=0.01)
    assert rt["extrapolated_range_km"] == pytest.approx(r.report["range_km"])
    assert r.aligned["time_s"].iat[-1] <= 480.0


def test_depletion_ends_when_the_rig_loses_the_trace():
    n = 6001
    target = np.full(n, 72.0)
    v = target.copy()
    v[4000:] = 60.0  # from 400 s the rig falls 12 km/h below the target and stays there
    r = analyze_frames(_range_rig(v, target, np.linspace(90.0, 80.0, n)))
    rt = r.report["range_test"]
    assert rt["end_reason"] == "trace_lost"
    assert rt["end_time_s"] == pytest.approx(400.0, abs=1e-6)
    # 399.9 s at 72 km/h, then the trapezoid of the step to 60 km/h
    assert rt["measured_range_km"] == pytest.approx((399.9 * 72 + 0.1 * 66) / 3600, abs=1e-9)
    assert rt["end_violation"]["side"] == "below"
    assert any("lost the trace" in w for w in r.warnings)


def test_a_short_dip_below_the_band_does_not_end_the_test():
    n = 6001
    target = np.full(n, 72.0)
    v = target.copy()
    v[4000:4019] = 60.0  # 1.9 s: shorter than the 2 s the CFR allows
    r = analyze_frames(_range_rig(v, target, np.full(n, 90.0)))
    assert r.report["range_test"]["end_reason"] == "end_of_recording"
    assert r.report["range_test"]["measured_range_km"] is None
    assert range_test.TRACE_LOST_S == 2.0


def test_soc_min_time_is_from_above_only():
    t = np.arange(5.0)
    assert range_test.soc_min_time_s(t, np.array([8.0, 7, 6, 5, 4]), 10.0) is None
    assert range_test.soc_min_time_s(t, np.array([12.0, 11, 9, np.nan, 4]), 10.0) == 1.5


def test_coulomb_count_below_empty_is_floored_and_warned():
    t = np.arange(0, 100.01, DT)
    rig = pd.DataFrame({"time_s": t, "dc_current_a": np.full(t.size, 3600.0)})  # 100 Ah
    r = analyze_frames(rig)
    assert r.report["soc"]["coulomb"]["end_pct"] >= 0.0
    # the count reaches soc_min_pct first: the test ends there (95 -> 10 % of 66 Ah: 56.1 s)
    assert r.report["range_test"]["end_time_s"] == pytest.approx(56.1, abs=1e-6)


def _nedc_sessions(times: int, slow_rep: int | None) -> pd.DataFrame:
    """The NEDC target driven `times` times (no pause), rig = target (+ 4 km/h in one rep)."""
    t, v, c = _repeated("nedc", times, pause_s=0.0)
    rig = v.copy()
    if slow_rep is not None:
        per = int(round(c.duration_s / DT))
        sl = slice((slow_rep - 1) * per, slow_rep * per)
        rig[sl] = np.where(rig[sl] > 20, rig[sl] * 1.05, rig[sl])
    return pd.DataFrame({"time_s": t, "target_speed_kmh": v, "vehicle_speed_kmh": rig})


@pytest.mark.slow
def test_repetitions_carry_their_figures_and_a_failing_one_is_named():
    from rigval.sims.vehicle import load_vehicle

    rig = _nedc_sessions(3, slow_rep=2)
    sim = rig.rename(columns={"vehicle_speed_kmh": "x"}).assign(
        vehicle_speed_kmh=rig["target_speed_kmh"]
    )
    r = analyze_frames(
        rig, sim.drop(columns="x"), metadata={"cycle": "nedc"}, vehicle=load_vehicle()
    )
    reps = r.report["segments"]
    assert len(reps) == 3 and [len(s["phases"]) for s in reps] == [5, 5, 5]
    assert sum(s["distance_km"] for s in reps) == pytest.approx(r.report["distance_km"], rel=1e-9)
    rmsse = [s["j2951"]["rmsse_kmh"] for s in reps]
    assert rmsse[1] > 1.3 > max(rmsse[0], rmsse[2])
    over = r.report["j2951_repetitions"]
    assert over["max"]["rmsse_kmh"] == pytest.approx(rmsse[1])
    assert over["mean"]["rmsse_kmh"] == pytest.approx(np.mean(rmsse))
    iso = [s["signals"]["vehicle_speed_kmh"]["iso18571"]["overall"] for s in reps]
    session = r.report["signals"]["vehicle_speed_kmh"]
    assert session["iso18571"]["overall"] == min(iso)
    assert session["iso18571_mean"]["overall"] == pytest.approx(np.mean(iso))
    (res,) = evaluate(r.report, [Criterion("speed_rmsse", "j2951.rmsse_kmh", "max", 1.3)])
    assert res.status == "FAIL" and res.failed_repetitions == (2,)
    assert "repetition 2" in res.message
