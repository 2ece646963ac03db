"""Overlap sums of one trace against another shifted by every lag, in O(n log n).

The Pearson correlation at each lag (clock alignment, ISO/TS 18571's phase shift) needs, per
lag, the overlap's length and its centred sums; an FFT correlation gives the cross sums and
cumulative sums give the rest, instead of one pass over the overlap per lag.
"""

import numpy as np


def _fft_size(n: int) -> int:
    """Smallest 2^i 3^j 5^k >= n: scipy.fft.next_fast_len(n, real=True)."""
    best = 1 << max(n - 1, 0).bit_length()
    f5 = 1
    while f5 < best:
        f35 = f5
        while f35 < best:
            f = f35 << max(-(-n // f35) - 1, 0).bit_length()  # times the power of 2 reaching n
            best = min(best, f)
            f35 *= 3
        f5 *= 5
    return best


def cross_sums(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """sum_i a[i + k] b[i] for k = -(len(b) - 1) .. len(a) - 1: scipy.signal.correlate(a, b,
    "full", method="fft") bit for bit (same FFT size), without importing scipy.signal (~1 s)."""
    if a.size == 1 or b.size == 1:
        return a * b[::-1]  # as scipy: no transform along a length-1 axis
    n = a.size + b.size - 1
    size = _fft_size(n)
    return np.fft.irfft(np.fft.rfft(a, size) * np.fft.rfft(b[::-1], size), size)[:n]


def lagged_centred_sums(
    x: np.ndarray, y: np.ndarray, lags: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For each lag, over the overlap of x[i + lag] with y[i]: (sum dx dy, sum dx^2, sum dy^2,
    overlap length), d the deviation from the overlap's mean (variances clipped at 0).

    Both traces are centred on their global mean first, so the sums carry no large common
    offset. Every lag must leave an overlap: -(len(y) - 1) <= lag <= len(x) - 1.
    """
    a = x - x.mean()
    b = y - y.mean()
    a_lo = np.maximum(lags, 0)
    b_lo = np.maximum(-lags, 0)
    m = np.minimum(a.size - a_lo, b.size - b_lo)
    ca = np.concatenate(([0.0], np.cumsum(a)))
    ca2 = np.concatenate(([0.0], np.cumsum(a * a)))
    cb = np.concatenate(([0.0], np.cumsum(b)))
    cb2 = np.concatenate(([0.0], np.cumsum(b * b)))
    sa, saa = ca[a_lo + m] - ca[a_lo], ca2[a_lo + m] - ca2[a_lo]
    sb, sbb = cb[b_lo + m] - cb[b_lo], cb2[b_lo + m] - cb2[b_lo]
    sab = cross_sums(a, b)[b.size - 1 + lags]  # sum a[i+lag] b[i]
    return (sab - sa * sb / m, np.maximum(saa - sa * sa / m, 0.0),
            np.maximum(sbb - sb * sb / m, 0.0), m)
