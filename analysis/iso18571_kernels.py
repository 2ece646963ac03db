"""Compiled (numba) kernels of the ISO/TS 18571 rating, apart from iso18571.py so that
importing the rating's constants and result type does not import numba."""

import math

import numba
import numpy as np


@numba.njit(cache=True)
def pearson_at_lags(ref: np.ndarray, cmp_: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """Exact (two-pass) Pearson r of ref[i] vs cmp_[i + lag] over the overlap, per lag."""
    n = ref.shape[0]
    out = np.full(lags.shape[0], np.nan)
    for idx in range(lags.shape[0]):
        lag = lags[idx]
        r0 = max(0, -lag)
        c0 = max(0, lag)
        m = n - abs(lag)
        sr = 0.0
        sc = 0.0
        for i in range(m):
            sr += ref[r0 + i]
            sc += cmp_[c0 + i]
        mr = sr / m
        mc = sc / m
        sxy = 0.0
        sxx = 0.0
        syy = 0.0
        for i in range(m):
            dr = ref[r0 + i] - mr
            dc = cmp_[c0 + i] - mc
            sxy += dr * dc
            sxx += dr * dr
            syy += dc * dc
        if sxx > 0.0 and syy > 0.0:
            out[idx] = sxy / math.sqrt(sxx * syy)
    return out


@numba.njit(cache=True)
def _antidiagonal(xs, ys, diag, up, left, out, steps):
    """One anti-diagonal of the DTW: out = (xs - ys)^2 + min(diag, up, left) with the step
    codes (0 diagonal, 1 up, 2 left; ties to the diagonal, then up). Branch-free, so LLVM
    vectorises it: the cells of an anti-diagonal do not depend on each other."""
    for t in range(out.shape[0]):
        diff = xs[t] - ys[t]
        best = diag[t]
        from_up = up[t] < best
        best = up[t] if from_up else best
        from_left = left[t] < best
        best = left[t] if from_left else best
        out[t] = diff * diff + best
        steps[t] = np.uint8(2) if from_left else (np.uint8(1) if from_up else np.uint8(0))


@numba.njit(cache=True)
def banded_dtw_l1(x: np.ndarray, y: np.ndarray, half_width: int, steps: np.ndarray) -> tuple:
    """DTW of x against y (squared-difference cost, symmetric steps of weight 1) inside
    |i - j| <= half_width; returns (sum |x_i - y_j|, sum |y_j|) along the optimal path.

    Swept by anti-diagonals d = i + j (costs held for d, d-1, d-2, indexed by row i + 1 and
    padded with inf). `steps` is a caller-owned (2n-1, half_width+1) uint8 scratch array:
    cell (i, j) at [i + j, i - ceil((i + j - half_width) / 2)].
    """
    n = x.shape[0]
    w = half_width
    y_rev = y[::-1].copy()  # y[d - i] = y_rev[n - 1 - d + i], contiguous in i
    cost2 = np.full(n + 2, np.inf)
    cost1 = np.full(n + 2, np.inf)
    cost0 = np.full(n + 2, np.inf)
    cost2[0] = 0.0  # the virtual cell (-1, -1) starts the path at (0, 0)
    for d in range(2 * n - 1):
        lo = max(0, d - n + 1, (d - w + 1) // 2)
        hi = min(n - 1, d, (d + w) // 2)
        off = (d - w + 1) // 2
        o = n - 1 - d
        _antidiagonal(x[lo : hi + 1], y_rev[o + lo : o + hi + 1], cost2[lo : hi + 1],
                      cost1[lo : hi + 1], cost1[lo + 1 : hi + 2], cost0[lo + 1 : hi + 2],
                      steps[d, lo - off : hi - off + 1])
        cost0[lo] = np.inf  # sentinels either side of the anti-diagonal
        cost0[hi + 2] = np.inf
        if d == 0:
            cost2[0] = np.inf
        cost2, cost1, cost0 = cost1, cost0, cost2
    i = n - 1
    j = n - 1
    err = 0.0
    norm = 0.0
    while True:
        err += abs(x[i] - y[j])
        norm += abs(y[j])
        if i == 0 and j == 0:
            break
        d = i + j
        step = steps[d, i - (d - w + 1) // 2]
        if step == 0:
            i -= 1
            j -= 1
        elif step == 1:
            i -= 1
        else:
            j -= 1
    return err, norm
