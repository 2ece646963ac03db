"""Rastering while decoding (rigval.analysis.raster): signals added in pieces give exactly
the resampling of each whole signal (align.resample_signal) and its gaps (align.find_gaps),
against hand values and on random pieces; out-of-order pieces are refused."""

import numpy as np
import pytest

from rigval.analysis import align
from rigval.analysis.raster import StreamRaster, raster_series


def test_hand_values_interpolate_hold_and_leave_gaps_nan():
    t = np.array([0.0, 0.1, 0.2, 0.3, 1.3, 1.4])  # a 1.0 s silence: longer than 0.5 s
    y = np.array([0.0, 1.0, 2.0, 3.0, 13.0, 14.0])
    r = raster_series([("v", t + 0.05, y), ("g", t, y)], {"g": "int"})
    np.testing.assert_allclose(r.time_s, np.arange(15) * 0.1)
    v = r.columns["v"]  # origin: the first sample of any signal (g at 0.0)
    np.testing.assert_allclose(v[1:4], [0.5, 1.5, 2.5])
    assert np.isnan(v[0]) and np.isnan(v[4:13]).all()
    assert r.columns["g"][3] == 3.0 and np.isnan(r.columns["g"][4:13]).all()
    assert r.gaps["v"] == [{"signal": "v", "start_s": 0.35, "end_s": 1.35}]
    assert r.samples == {"v": 6, "g": 6}


@pytest.mark.parametrize("seed", range(40))
def test_pieces_equal_the_whole_signal(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 3000))
    dt = float(rng.choice([0.01, 0.02, 0.1, 0.5, 1.0]))
    t = np.cumsum(rng.uniform(0, 2 * dt, n)) + rng.uniform(0, 3)
    if seed % 2:
        t[n // 2:] += rng.uniform(0, 5)  # a silence, maybe a gap
    t_ns = np.round(t * 1e9).astype(np.int64) + 1_700_000_000_000_000_000
    y = rng.normal(size=n)
    kind = "float" if seed % 3 else "int"
    cuts = np.sort(rng.integers(1, max(n, 2), int(rng.integers(0, 25))))
    pieces = np.split(np.arange(n), cuts)
    stream = StreamRaster({"a": kind})
    for i, p in enumerate(pieces):
        stream.add("a", t_ns[p], y[p])
        if i == 0:
            stream.start()
    got = stream.finish()
    t_s = (t_ns - t_ns[0]) / 1e9
    want = align.resample_signal(t_s, y, got.time_s, kind)
    np.testing.assert_array_equal(got.columns["a"], want)
    assert got.time_s[-1] <= t_s[-1] < got.time_s[-1] + 0.1 + 1e-9
    assert got.gaps["a"] == align.find_gaps("a", t_s)


def test_the_origin_waits_for_start_and_later_pieces_must_follow():
    stream = StreamRaster()
    stream.add("b", np.array([2_000_000_000, 3_000_000_000]), np.array([1.0, 2.0]))
    stream.add("a", np.array([1_000_000_000]), np.array([5.0]))  # earlier: held, not refused
    stream.start()
    stream.add("b", np.array([3_500_000_000]), np.array([3.0]))
    with pytest.raises(ValueError, match="samples at"):
        stream.add("b", np.array([3_200_000_000]), np.array([9.0]))
    r = stream.finish()
    assert r.time_s[0] == 0.0 and r.columns["a"][0] == 5.0  # time 0: a's sample
    np.testing.assert_allclose(r.columns["b"][10:26:5], [1.0, 1.5, 2.0, 3.0])  # 1, 2, 2.5 s
