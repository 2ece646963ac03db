"""Compiled (numba) kernels of the ISO/TS 18571 rating, apart from iso18571.py so that
importing the rating's constants and result type does not import numba.

The banded DTW sweeps anti-diagonals d = i + j: their cells do not depend on each other, so
the branch-free cell loop vectorises. Instead of a step code per band cell it keeps two cost
anti-diagonals every DTW_BLOCK (the checkpoints); the traceback recomputes, per block, only
the cone of rows the path can reach, with the same operations, so costs, tie order and path
equal a full forward sweep's bit for bit. The sweep skips the cells dearer than the
diagonal path (an upper bound of the optimum: ~40 % of a rated session's band), which
changes no cost the path or its ties depend on.
"""

import math

import numba
import numpy as np

DTW_BLOCK = 64  # anti-diagonals per checkpoint block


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


def dtw_checkpoints(n: int, half_width: int) -> np.ndarray:
    """Caller-owned scratch for banded_dtw_l1: anti-diagonals bK-2 and bK-1 of each block b,
    rows off-1 .. off+half_width+1 (off = ceil((d - half_width) / 2))."""
    return np.empty((2 * n // DTW_BLOCK + 1, 2, half_width + 3))


@numba.njit(cache=True)
def _cells(xs, ys, diag, up, left, out):
    """out = (xs - ys)^2 + min(diag, up, left), cell by cell (no loop-carried dependency)."""
    for t in range(out.shape[0]):
        diff = xs[t] - ys[t]
        best = diag[t]
        best = up[t] if up[t] < best else best
        best = left[t] if left[t] < best else best
        out[t] = diff * diff + best


@numba.njit(cache=True)
def _rows(n, w, d):
    """First and last row i of anti-diagonal d inside the matrix and |i - j| <= w."""
    return max(0, d - n + 1, (d - w + 1) // 2), min(n - 1, d, (d + w) // 2)


@numba.njit(cache=True)
def _diagonal_cost(x, y_rev):
    """The sweep's cost of the diagonal path, cell by cell as _cells adds it, with a margin
    for rounding: no cell of the optimal path costs more (costs only grow along a path)."""
    n = x.shape[0]
    total = 0.0
    for i in range(n):
        diff = x[i] - y_rev[n - 1 - i]
        total = diff * diff + total
    return total * (1.0 + 1e-9)


@numba.njit(cache=True)
def _forward(x, y_rev, w, ck):
    """Cost sweep by anti-diagonals (three rows of costs indexed by row + 1, inf
    everywhere but a row's live cells); saves anti-diagonals bK-2 and bK-1 into ck[b].
    A cell dearer than the diagonal path (`_diagonal_cost`) cannot be on the optimal path
    nor decide a cheaper cell: it is left inf and each anti-diagonal spans only the rows
    its live neighbours reach, so costs, ties and path equal the full band's."""
    n = x.shape[0]
    bound = _diagonal_cost(x, y_rev)
    bufs = np.full((3, n + 2), np.inf)  # anti-diagonal d lives in bufs[d % 3]
    bufs[1, 0] = 0.0  # anti-diagonal -2: the virtual cell (-1, -1) starts the path at (0, 0)
    live = np.empty((3, 2), np.int64)  # per buffer: its first and last live row
    live[1, 0], live[1, 1] = -1, -1
    live[2, 0], live[2, 1] = n + 2, -n - 2  # anti-diagonal -1: none
    live[0, 0], live[0, 1] = n + 2, -n - 2
    for d in range(-2, 2 * n - 1):
        k2, k1, k0 = (d + 1) % 3, (d + 2) % 3, d % 3
        c2, c1, c0 = bufs[k2], bufs[k1], bufs[k0]
        if d >= 0:
            lo, hi = _rows(n, w, d)
            lo = max(lo, min(live[k2, 0] + 1, live[k1, 0]))
            hi = min(hi, max(live[k2, 1] + 1, live[k1, 1] + 1))
            if live[k0, 0] <= live[k0, 1]:  # anti-diagonal d - 3's cells outside these rows
                c0[live[k0, 0] + 1 : min(live[k0, 1], lo - 1) + 2] = np.inf
                c0[max(live[k0, 0], hi + 1) + 1 : live[k0, 1] + 2] = np.inf
            if lo <= hi:
                o = n - 1 - d  # y[d - i] = y_rev[o + i]
                _cells(x[lo : hi + 1], y_rev[o + lo : o + hi + 1], c2[lo : hi + 1],
                       c1[lo : hi + 1], c1[lo + 1 : hi + 2], c0[lo + 1 : hi + 2])
            while lo <= hi and c0[lo + 1] > bound:
                c0[lo + 1] = np.inf
                lo += 1
            while lo <= hi and c0[hi + 1] > bound:
                c0[hi + 1] = np.inf
                hi -= 1
            live[k0, 0], live[k0, 1] = lo, hi
        if (d + 2) % DTW_BLOCK < 2:
            off = (d - w + 1) // 2
            for k in range(w + 3):
                r = off - 1 + k
                ck[(d + 2) // DTW_BLOCK, (d + 2) % DTW_BLOCK, k] = (
                    c0[r + 1] if -1 <= r <= n else np.inf
                )


@numba.njit(cache=True)
def _block(x, y_rev, w, ck, b, top):
    """Block b's anti-diagonals recomputed from its checkpoints on the rows the path can
    reach from row `top`: blk[t, row - base + 1] is anti-diagonal bK - 2 + t, exact on rows
    >= base + t (each row needs only rows <= itself and the row below)."""
    n = x.shape[0]
    base = top - DTW_BLOCK - 2
    blk = np.full((DTW_BLOCK + 2, DTW_BLOCK + 5), np.inf)
    for t in range(2):
        off = (b * DTW_BLOCK - 2 + t - w + 1) // 2
        for r in range(max(base - 1, off - 1), min(top, off + w + 1) + 1):
            blk[t, r - base + 1] = ck[b, t, r - off + 1]
    for t in range(2, min(DTW_BLOCK + 2, 2 * n + 1 - b * DTW_BLOCK)):
        d = b * DTW_BLOCK - 2 + t
        lo, hi = _rows(n, w, d)
        lo = max(lo, base + t)
        hi = min(hi, top)
        if lo <= hi:
            o = n - 1 - d
            a = lo - base + 1
            e = hi - base + 1
            _cells(x[lo : hi + 1], y_rev[o + lo : o + hi + 1], blk[t - 2, a - 1 : e],
                   blk[t - 1, a - 1 : e], blk[t - 1, a : e + 1], blk[t, a : e + 1])
    return blk, base


@numba.njit(cache=True)
def banded_dtw_l1(x: np.ndarray, y: np.ndarray, half_width: int, ck: np.ndarray) -> tuple:
    """DTW of x against y (squared-difference cost, symmetric steps of weight 1) inside
    |i - j| <= half_width; returns (sum |x_i - y_j|, sum |y_j|) along the optimal path.

    Ties prefer the diagonal, then (i-1, j), then (i, j-1). `ck` is dtw_checkpoints(n, w).
    """
    n = x.shape[0]
    y_rev = y[::-1].copy()
    _forward(x, y_rev, half_width, ck)
    i = n - 1
    j = n - 1
    err = 0.0
    norm = 0.0
    b = -1
    blk, base = np.empty((1, 1)), 0
    while True:
        err += abs(x[i] - y[j])
        norm += abs(y[j])
        if i == 0 and j == 0:
            break
        if (i + j) // DTW_BLOCK != b:  # entering block b: its cone below row i
            b = (i + j) // DTW_BLOCK
            blk, base = _block(x, y_rev, half_width, ck, b, i)
        t = i + j - b * DTW_BLOCK + 2
        best = blk[t - 2, i - base]
        step = 0
        if blk[t - 1, i - base] < best:
            best = blk[t - 1, i - base]
            step = 1
        if blk[t - 1, i - base + 1] < best:
            step = 2
        i -= step != 2
        j -= step != 1
    return err, norm
