"""SAE J2951 ratings and 40 CFR 600.109 speed-tolerance violations on hand-built traces."""

import numpy as np
import pytest

from rigval.analysis.drive_quality import TOLERANCE_KMH, j2951, speed_tolerance_violations

ROAD = {"f0_n": 150.0, "f1_n_per_mps": 2.0, "f2_n_per_mps2": 0.45, "etw_kg": 1780.0}


def _cycle() -> tuple[np.ndarray, np.ndarray]:
    """A trapezoid cycle at 1 Hz: idle, accelerate, cruise 50 km/h, brake, idle."""
    t = np.arange(0, 121, 1.0)
    v = np.interp(t, [0, 10, 30, 80, 100, 120], [0, 0, 50, 50, 0, 0])
    return t, v


def test_identical_traces_rate_zero():
    t, v = _cycle()
    r = j2951(t, v, v.copy(), **ROAD)
    assert r.to_dict() == {k: 0.0 for k in r.to_dict()}


def test_scaled_trace_gives_expected_distance_rating():
    t, v = _cycle()
    r = j2951(t, v, 1.05 * v, **ROAD)
    assert r.dr_pct == pytest.approx(5.0, abs=1e-9)
    assert r.ascr_pct == pytest.approx(5.0, abs=1e-9)  # accelerations scale too
    assert r.iwr_pct == pytest.approx(5.0 * 2.05, rel=1e-9)  # IW ~ a*v: 1.05^2 - 1
    assert r.eer_pct == pytest.approx(100 * (1 - 1.05 / (1 + r.er_pct / 100)))
    assert r.rmsse_kmh > 0


def test_cruise_hand_calculation():
    # constant 36 km/h = 10 m/s for 20 s: CE = F_RL*d, no inertia work
    t = np.arange(0, 20.01, 0.1)
    v_t = np.full_like(t, 36.0)
    v_d = np.full_like(t, 39.6)
    r = j2951(t, v_t, v_d, **ROAD)
    f_t = 150 + 2 * 10 + 0.45 * 100
    f_d = 150 + 2 * 11 + 0.45 * 121
    assert r.dr_pct == pytest.approx(10.0)
    assert r.er_pct == pytest.approx(100 * (f_d * 11 - f_t * 10) / (f_t * 10))
    assert r.rmsse_kmh == pytest.approx(3.6)


def test_speed_tolerance_violation_span():
    t = np.arange(0, 60.01, 0.1)
    target = np.full_like(t, 50.0)
    driven = target.copy()
    driven[(t >= 10) & (t < 13)] += TOLERANCE_KMH + 1.0  # 3 s above the band
    driven[(t >= 30) & (t < 31.5)] -= TOLERANCE_KMH + 2.0  # 1.5 s: allowed
    v = speed_tolerance_violations(t, target, driven)
    assert len(v) == 1
    assert v[0]["side"] == "above"
    assert v[0]["start_s"] == pytest.approx(10.0)
    assert v[0]["duration_s"] == pytest.approx(3.0)
    assert v[0]["max_excess_kmh"] == pytest.approx(1.0)


def test_band_uses_target_extremes_within_one_second():
    t = np.arange(0, 30.01, 0.1)
    target = np.interp(t, [0, 10, 20, 30], [0, 0, 36, 36])  # ramps 3.6 km/h per second
    driven = np.interp(t - 0.9, t, target)  # 0.9 s late: inside the +-1 s window
    assert speed_tolerance_violations(t, target, driven) == []
    late = np.interp(t - 3.0, t, target)  # 3 s late: 10.8 km/h behind, minus 3.6 slack
    assert len(speed_tolerance_violations(t, target, late)) == 1


def test_bad_input():
    with pytest.raises(ValueError):
        j2951(np.array([0, 1, 1.0]), np.zeros(3), np.zeros(3), **ROAD)
    with pytest.raises(ValueError):
        speed_tolerance_violations(np.arange(5.0), np.zeros(5), np.full(5, np.nan))
