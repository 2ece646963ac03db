"""The numpy twins of scipy.signal's correlate (FFT) and find_peaks, used so that an analysis
need not import scipy.signal (~1 s), give scipy's results bit for bit."""

import numpy as np
import pytest
from scipy.signal import correlate, find_peaks

from rigval.analysis import segments
from rigval.analysis.lagged_sums import cross_sums


@pytest.mark.parametrize("na, nb", [(1, 1), (1, 9), (9, 1), (2, 2), (7, 3), (3, 7), (97, 89),
                                    (13718, 13718), (13718, 1371), (1000, 13718)])
def test_cross_sums_equal_scipy_fft_correlate_bit_for_bit(na, nb):
    rng = np.random.default_rng(na * 1000 + nb)
    a, b = rng.normal(size=na), rng.normal(size=nb)
    full = correlate(a, b, mode="full", method="fft")
    assert np.array_equal(cross_sums(a, b), full)
    if na >= nb:
        assert np.array_equal(cross_sums(a, b)[nb - 1 : na],
                              correlate(a, b, mode="valid", method="fft"))


def test_cross_sums_by_hand():
    # sum a[i + k] b[i] for k = -1, 0, 1, 2: [1*5, 1*4 + 2*5, 2*4 + 3*5, 3*4]
    assert np.allclose(cross_sums(np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0])),
                       [5.0, 14.0, 23.0, 12.0])


def test_find_peaks_equals_scipy_with_plateaus_heights_and_distances():
    rng = np.random.default_rng(0)
    for trial in range(2000):
        x = rng.normal(size=int(rng.integers(1, 200)))
        if trial % 2:
            x = np.round(x, 1)  # plateaus and ties
        height, distance = float(rng.normal() * 0.5), int(rng.integers(1, 40))
        want = find_peaks(x, height=height, distance=distance)[0]
        assert np.array_equal(segments._find_peaks(x, height, distance), want), trial


def test_find_peaks_by_hand():
    x = np.array([0.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 2.0, 0.0, 5.0, 5.0])
    # plateau 1-3 peaks at its middle; 5 at the end is no peak (no lower right neighbour)
    assert segments._find_peaks(x, 0.5, 1).tolist() == [2, 5, 7]
    assert segments._find_peaks(x, 1.5, 1).tolist() == [5, 7]
    assert segments._find_peaks(x, 0.5, 3).tolist() == [2, 5]  # 3.0 evicts 7 (2 away), not 2
    assert segments._find_peaks(x, 0.5, 4).tolist() == [5]
