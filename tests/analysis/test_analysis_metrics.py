"""Error metrics and the ISO/TS 18571 rating, against hand calculations and a full-matrix
(unbanded where the band is the whole matrix) reference computation."""

import math

import numpy as np
import pytest

from rigval.analysis import iso18571 as iso
from rigval.analysis.iso18571_kernels import banded_dtw_l1, dtw_checkpoints
from rigval.analysis.metrics import error_metrics, grade, iso18571


def _trace(n: int = 600, dt: float = 0.1, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) * dt
    rng = np.random.default_rng(seed)
    y = 40 + 30 * np.sin(2 * np.pi * t / 25) + 10 * np.sin(2 * np.pi * t / 7.3)
    y += np.convolve(rng.normal(0, 1, n), np.ones(5) / 5, mode="same")
    return t, y


def test_error_metrics_hand_case():
    ref = np.array([0.0, 1.0, 2.0, 3.0])
    cmp_ = np.array([1.0, 1.0, 2.0, 5.0])  # errors 1, 0, 0, 2
    m = error_metrics(ref, cmp_)
    assert m["rmse"] == pytest.approx(math.sqrt(5 / 4))
    assert m["nrmse"] == pytest.approx(math.sqrt(5 / 4) / 3)
    assert m["mae"] == pytest.approx(0.75)
    assert m["max_abs_error"] == 2.0
    assert m["bias"] == pytest.approx(0.75)
    assert m["r2"] == pytest.approx(1 - 5 / 5.0)  # SS_tot = 2.25+0.25+0.25+2.25
    assert m["pearson_r"] == pytest.approx(np.corrcoef(ref, cmp_)[0, 1])


def test_error_metrics_identical_and_nan_pairs_dropped():
    t, y = _trace()
    m = error_metrics(y, y.copy())
    assert m["rmse"] == 0 and m["mae"] == 0 and m["bias"] == 0
    assert m["pearson_r"] == pytest.approx(1.0) and m["r2"] == 1.0
    y2 = y.copy()
    y2[5] = np.nan
    assert error_metrics(y, y2)["n"] == y.size - 1


def test_identical_traces_rate_one():
    t, y = _trace()
    r = iso18571(t, y, y.copy())
    assert (r.corridor, r.phase, r.magnitude, r.slope, r.overall) == (1, 1, 1, 1, 1)
    assert r.grade == "excellent" and r.shift_samples == 0


@pytest.mark.parametrize("k", [1, 7, 40])
def test_pure_delay_phase_score_follows_formula(k):
    n = 600
    t, y = _trace(n + k)
    ref = y[k:]  # the comparison is the same trace delayed by k samples
    cmp_ = y[:n]
    r = iso18571(t[:n], ref, cmp_)
    assert r.shift_samples == k
    assert r.shift_s == pytest.approx(k * 0.1)
    assert r.phase == pytest.approx((0.2 * n - k) / (0.2 * n))
    # after the phase correction the overlapping parts are identical
    assert r.magnitude == 1.0 and r.slope == 1.0


def test_delay_of_opposite_sign():
    n = 500
    t, y = _trace(n + 12)
    r = iso18571(t[:n], y[:n], y[12:])  # comparison leads
    assert r.shift_samples == -12


def test_corridor_hand_case():
    ref = np.full(20, 10.0)
    ref[0] = 10.0
    # inner 0.5, outer 5: deviations 0.2 -> 1, 2.75 -> ((5-2.75)/4.5)^2 = 0.25, 6 -> 0
    cmp_ = ref + np.array([0.2] * 10 + [2.75] * 5 + [6.0] * 5)
    assert iso.corridor_score(ref, cmp_) == pytest.approx((10 + 5 * 0.25) / 20)


def _full_dtw_l1(x, y, half_width):
    n = len(x)
    big = np.full((n + 1, n + 1), np.inf)
    big[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, n + 1):
            if abs(i - j) > half_width:
                continue
            big[i, j] = (x[i - 1] - y[j - 1]) ** 2 + min(
                big[i - 1, j - 1], big[i - 1, j], big[i, j - 1]
            )
    i, j, err, norm = n, n, 0.0, 0.0
    while i > 0 and j > 0:
        err += abs(x[i - 1] - y[j - 1])
        norm += abs(y[j - 1])
        if i == 1 and j == 1:
            break
        options = [(big[i - 1, j - 1], -1, -1), (big[i - 1, j], -1, 0), (big[i, j - 1], 0, -1)]
        best = min(o[0] for o in options)
        _, di, dj = next(o for o in options if o[0] == best)
        i, j = i + di, j + dj
    return err, norm


@pytest.mark.parametrize("half_width", [0, 3, 12, 79])
def test_banded_dtw_equals_full_matrix(half_width):
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=80))
    y = np.cumsum(rng.normal(size=80))
    got = banded_dtw_l1(x, y, half_width, dtw_checkpoints(80, half_width))
    assert got == _full_dtw_l1(x, y, half_width)  # same operations in the same order: bit-exact


@pytest.mark.parametrize(
    ("n", "half_width"), [(1, 0), (2, 1), (7, 0), (7, 2), (31, 5), (31, 30), (150, 40), (301, 7)]
)
def test_banded_dtw_ties_and_edges_equal_full_matrix(n, half_width):
    """Few distinct values make many equal costs, so the tie order (diagonal, then up, then
    left) decides the path; odd lengths and narrow bands exercise the band edges."""
    rng = np.random.default_rng(n + half_width)
    x = rng.integers(0, 3, n).astype(float)
    y = rng.integers(0, 3, n).astype(float)
    assert banded_dtw_l1(x, y, half_width, dtw_checkpoints(n, half_width)) == _full_dtw_l1(
        x, y, half_width
    )


@pytest.mark.parametrize("case", ["shifted", "scaled", "offset", "noisy"])
def test_banded_dtw_pruned_past_the_diagonal_cost_equals_full_matrix(case):
    """Similar traces, as rated: most band cells cost more than the diagonal path and are
    pruned (iso18571_kernels._forward); the cost, ties and path stay the full matrix's."""
    n, half_width = 240, 24
    x = np.sin(np.arange(n) / 9.0) * 10
    y = {"shifted": np.roll(x, 4), "scaled": 1.3 * x, "offset": x + 2.0,
         "noisy": x + np.random.default_rng(5).normal(scale=0.2, size=n)}[case]
    assert banded_dtw_l1(x, y, half_width, dtw_checkpoints(n, half_width)) == _full_dtw_l1(
        x, y, half_width
    )


def test_pearson_by_lag_matches_numpy():
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=50), rng.normal(size=50)
    rho = iso._pearson_by_lag(a, b, 10)
    for idx, lag in enumerate(range(-10, 11)):
        if lag >= 0:
            want = np.corrcoef(a[: 50 - lag], b[lag:])[0, 1]
        else:
            want = np.corrcoef(a[-lag:], b[: 50 + lag])[0, 1]
        assert rho[idx] == pytest.approx(want, rel=1e-10)


def test_scaled_trace_magnitude_and_slope():
    t, y = _trace()
    r = iso18571(t, y, 1.1 * y)
    assert r.shift_samples == 0 and r.phase == 1.0
    assert r.slope == pytest.approx((2 - 0.1) / 2)
    assert r.magnitude <= 1.0 and r.magnitude >= (0.5 - 0.1) / 0.5 - 1e-9


def test_grades_and_bad_input():
    assert [grade(x) for x in (0.95, 0.94, 0.81, 0.6, 0.2)] == [
        "excellent",
        "good",
        "good",
        "fair",
        "poor",
    ]
    t, y = _trace(50)
    with pytest.raises(ValueError):
        iso18571(t, y, y[:-1])
    bad = y.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError):
        iso18571(t, y, bad)
    with pytest.raises(ValueError):
        iso18571(t**2, y, y)


def test_flat_zero_reference_does_not_divide_by_zero():
    t = np.arange(30) * 0.1
    z = np.zeros(30)
    r = iso18571(t, z, z)
    assert r.overall == 1.0


def _reference_rating(ref, cmp_):
    """ISO/TS 18571 written out directly (loops, full DTW matrix) as the open reference
    implementation computes it, for a small trace."""
    n = ref.size
    max_lag = int(np.floor(0.2 * n))
    best, shift = -2.0, 0
    for lag in sorted(range(-max_lag, max_lag + 1), key=abs):
        r = ref[max(0, -lag) : n - max(0, lag)]
        c = cmp_[max(0, lag) : n - max(0, -lag)]
        rho = np.corrcoef(r, c)[0, 1]
        if rho > best + 1e-12:
            best, shift = rho, lag
    t_norm = np.max(np.abs(ref))
    dev = np.abs(cmp_ - ref)
    a, b = 0.05 * t_norm, 0.5 * t_norm
    z = np.mean([1.0 if d < a else 0.0 if d > b else ((b - d) / (b - a)) ** 2 for d in dev])
    e_p = max(0.0, (0.2 * n - abs(shift)) / (0.2 * n))
    r_s = ref[max(0, -shift) : n - max(0, shift)]
    c_s = cmp_[max(0, shift) : n - max(0, -shift)]
    m = r_s.size
    err, norm = _full_dtw_l1(c_s, r_s, int(np.ceil(0.1 * m)) - 1)
    e_m = max(0.0, (0.5 - err / norm) / 0.5)
    d_r = iso._smoothed_derivative(r_s, 0.1)
    d_c = iso._smoothed_derivative(c_s, 0.1)
    e_s = max(0.0, (2 - np.sum(np.abs(d_c - d_r)) / np.sum(np.abs(d_r))) / 2)
    return z, e_p, e_m, e_s


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rating_equals_direct_reference_computation(seed):
    rng = np.random.default_rng(seed)
    t, y = _trace(200, seed=seed)
    cmp_ = np.roll(y, int(rng.integers(-8, 9))) * rng.uniform(0.8, 1.2) + rng.normal(0, 2, 200)
    r = iso18571(t, y, cmp_)
    z, e_p, e_m, e_s = _reference_rating(y, cmp_)
    assert (r.corridor, r.phase, r.magnitude, r.slope) == pytest.approx(
        (z, e_p, e_m, e_s), rel=1e-9
    )
    assert r.overall == pytest.approx(0.4 * z + 0.2 * (e_p + e_m + e_s), rel=1e-9)
