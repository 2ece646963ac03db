"""Alignment of a sim trace to a rig trace: known offsets and drift, resampling policy, gaps."""

import numpy as np
import pandas as pd
import pytest

from rigval.analysis.align import (
    estimate_alignment,
    estimate_offset_s,
    find_gaps,
    frame_series,
    resample_series,
    resample_signal,
)


def _speed(t: np.ndarray) -> np.ndarray:
    """A drive-cycle-like speed: smooth random bumps with idles, km/h."""
    rng = np.random.default_rng(7)
    knots_t = np.arange(0, t.max() + 20, 10.0)
    knots_v = np.clip(rng.normal(40, 30, knots_t.size), 0, 120)
    knots_v[::5] = 0
    from scipy.interpolate import PchipInterpolator

    return PchipInterpolator(knots_t, knots_v)(t)


@pytest.mark.parametrize("k", [0, 3, 17, -9])
def test_delay_of_k_samples_found_within_a_sample(k):
    t = np.arange(0, 1180, 0.1)
    v = _speed(t)
    # the rig saw the same trace k samples later: rig(t) = sim(t - k dt)
    rig_t = t + k * 0.1
    offset, rho = estimate_offset_s(rig_t, v, t, v)
    assert abs(offset - k * 0.1) < 0.1
    assert rho == pytest.approx(1.0)


def test_sub_sample_offset():
    t = np.arange(0, 600, 0.1)
    offset, _ = estimate_offset_s(t, _speed(t - 0.234), t, _speed(t))
    assert offset == pytest.approx(0.234, abs=0.005)


def test_offset_and_drift():
    sim_t = np.arange(0, 1180, 0.1)
    v = _speed(sim_t)
    drift_ppm, offset_s = 400.0, 1.3
    rig_t = sim_t * (1 + drift_ppm * 1e-6) + offset_s  # same samples, stretched rig clock
    a = estimate_alignment(rig_t, v, sim_t, v)
    assert a.time_offset_s == pytest.approx(offset_s, abs=0.02)
    assert a.drift_ppm == pytest.approx(drift_ppm, abs=15)
    assert a.sim_to_rig_time(np.array([1000.0]))[0] == pytest.approx(1000.4 + 1.3, abs=0.05)


def test_float_interpolates_int_holds_previous():
    t = np.array([0.0, 0.2, 0.4])
    grid = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    f = resample_signal(t, np.array([0.0, 2.0, 4.0]), grid, "float")
    g = resample_signal(t, np.array([1.0, 2.0, 1.0]), grid, "int")
    np.testing.assert_allclose(f[:5], [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(g[:5], [1, 1, 2, 2, 1])
    assert np.isnan(f[5]) and np.isnan(g[5])  # past the last sample


def test_no_interpolation_across_long_gap():
    t = np.array([0.0, 0.1, 0.2, 3.0, 3.1])
    y = np.arange(5.0)
    grid = np.arange(0, 3.15, 0.1)
    out = resample_signal(t, y, grid, "float", max_gap_s=0.5)
    assert np.isnan(out[5]) and np.isnan(out[25])
    assert out[2] == 2 and out[30] == 3 and out[31] == pytest.approx(4)
    assert find_gaps("x", t, max_gap_s=0.5) == [{"signal": "x", "start_s": 0.2, "end_s": 3.0}]


def test_resample_series_uses_canonical_kind():
    df = pd.DataFrame({"time_s": [0.0, 1.0], "gear": [1, 2], "motor_speed_rpm": [0.0, 100.0]})
    out = resample_series(frame_series(df), np.array([0.0, 0.5, 1.0]), prefix="rig.", max_gap_s=2)
    assert out["rig.gear"].tolist() == [1, 1, 2]
    assert out["rig.motor_speed_rpm"].tolist() == [0, 50, 100]


def test_repeated_cycle_prefers_the_smallest_shift():
    # four identical 100 s "ECE" parts; the rig saw only the first 150 s, started 2.5 s late
    part_t = np.arange(0, 100, 0.1)
    part = _speed(part_t)
    sim_t = np.arange(0, 400, 0.1)
    sim_v = np.tile(part, 4)
    rig_t = np.arange(0, 150, 0.1)
    rig_v = np.interp(rig_t - 2.5, sim_t, sim_v)
    a = estimate_alignment(rig_t, rig_v, sim_t, sim_v)
    assert a.time_offset_s == pytest.approx(2.5, abs=0.02)
    assert abs(a.drift_ppm) < 50
