"""Align the simulation with the rig: time offset (sub-sample cross-correlation of vehicle
speed), linear clock drift, and resampling of both onto one raster with a gap policy.

Time model: rig_time = sim_time * (1 + drift_ppm * 1e-6) + time_offset_s.
Resampling (as asammdf): float signals interpolate linearly, int/enum signals hold the
previous sample; no value is made up across a gap longer than the gap threshold (NaN there).
"""

from dataclasses import dataclass

import numpy as np
import pandas as pd

from rigval.analysis.lagged_sums import cross_sums, lagged_centred_sums
from rigval.base.signals import resample_kind

RASTER_DT_S = 0.1  # common raster, 10 Hz (the J2951 rate)
MAX_GAP_S = 0.5  # a longer silence of a signal is a gap (NaN), not interpolated
GAP_MEDIAN_FACTOR = 2.5  # ... or longer than this many of the signal's own sample intervals
GAP_MEDIAN_INTERVALS = 1000  # (the median of its first this many)
DRIFT_WINDOWS = 6  # windows whose offsets the drift is fitted through
DRIFT_SEARCH_S = 2.0  # each window searches +- this around the global offset
MIN_OVERLAP_FRACTION = 0.5  # of the shorter trace: shorter overlaps correlate by chance
PEAK_TIE_R = 0.01  # correlation peaks this close to the best tie; the smallest shift wins
TIME_EPS_S = 1e-4  # a sample this close to a raster point counts as on it (offset estimates
# resolve ~1e-3 of a sample; clocks round): keeps held signals from flipping one step late


@dataclass(frozen=True)
class Alignment:
    """Offset and drift of the simulation relative to the rig, and the peak correlation."""

    time_offset_s: float
    drift_ppm: float
    correlation: float

    def sim_to_rig_time(self, sim_time_s: np.ndarray) -> np.ndarray:
        return np.asarray(sim_time_s) * (1.0 + self.drift_ppm * 1e-6) + self.time_offset_s


def _uniform(t: np.ndarray, y: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    keep = np.isfinite(t) & np.isfinite(y)
    t, y = t[keep], y[keep]
    if t.size < 2:
        raise ValueError("need at least 2 finite samples to align")
    grid = t[0] + np.arange(int((t[-1] - t[0]) / dt_s) + 1) * dt_s
    return grid, np.interp(grid, t, y)


def _parabolic_peak(c: np.ndarray, i: int) -> float:
    """Sub-sample position of the peak at index i by a parabola through i-1, i, i+1."""
    if 0 < i < c.size - 1:
        a, b, d = c[i - 1], c[i], c[i + 1]
        denom = a - 2 * b + d
        if np.isfinite(denom) and denom < 0:
            return i + 0.5 * (a - d) / denom
    return float(i)


def _normalized_xcorr(ref: np.ndarray, window: np.ndarray) -> np.ndarray:
    """Pearson r of `window` against every same-length slice of `ref` (len(ref) >= len(window))."""
    m = window.size
    w = window - window.mean()
    w_norm = np.sqrt(np.sum(w * w))
    num = cross_sums(ref, w)[m - 1 : ref.size]  # the "valid" lags: window inside ref
    c1 = np.concatenate(([0.0], np.cumsum(ref)))
    c2 = np.concatenate(([0.0], np.cumsum(ref * ref)))
    s1 = c1[m:] - c1[:-m]
    s2 = c2[m:] - c2[:-m]
    var = np.maximum(s2 - s1 * s1 / m, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = num / (np.sqrt(var) * w_norm)
    return np.where(np.isfinite(r), r, -np.inf)


def _pearson_all_lags(yr: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pearson r of rig[k + lag] vs sim[k] over each lag's overlap, for every lag (-inf where
    undefined); and the lags and overlap lengths."""
    lags = np.arange(-(ys.size - 1), yr.size)
    cov, var_r, var_s, m = lagged_centred_sums(yr, ys, lags)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = cov / np.sqrt(var_r * var_s)
    return np.where(np.isfinite(r), r, -np.inf), lags, m


def estimate_offset_s(
    rig_t: np.ndarray,
    rig_y: np.ndarray,
    sim_t: np.ndarray,
    sim_y: np.ndarray,
    *,
    dt_s: float = RASTER_DT_S,
    max_lag_s: float | None = None,
) -> tuple[float, float]:
    """Offset (rig_time - sim_time) maximising the Pearson correlation over the overlap,
    sub-sample; and the peak r. Overlaps shorter than half the shorter trace are not
    considered; among peaks within PEAK_TIE_R of the best (a repeated cycle such as the
    NEDC's four ECE-15 parts) the smallest |offset| wins. max_lag_s bounds the search."""
    gr, yr = _uniform(rig_t, rig_y, dt_s)
    gs, ys = _uniform(sim_t, sim_y, dt_s)
    r, lags, overlap = _pearson_all_lags(yr, ys)
    offsets = gr[0] + lags * dt_s - gs[0]
    ok = overlap >= max(3, MIN_OVERLAP_FRACTION * min(yr.size, ys.size))
    if max_lag_s is not None:
        ok &= np.abs(offsets) <= max_lag_s + dt_s
    score = np.where(ok, r, -np.inf)
    if not np.isfinite(score).any():
        raise ValueError("no overlap with a defined correlation")
    best = float(np.max(score))
    left = np.concatenate(([-np.inf], score[:-1]))
    right = np.concatenate((score[1:], [-np.inf]))
    peaks = np.flatnonzero((score >= best - PEAK_TIE_R) & (score >= left) & (score >= right))
    i = int(peaks[np.argmin(np.abs(offsets[peaks]))])

    def pearson_at(lag: int) -> float:
        r_lo, s_lo = max(0, lag), max(0, -lag)
        n = min(yr.size - r_lo, ys.size - s_lo)
        if n < 3:
            return -np.inf
        rho = np.corrcoef(yr[r_lo : r_lo + n], ys[s_lo : s_lo + n])[0, 1]
        return float(rho) if np.isfinite(rho) else -np.inf

    # sub-sample peak from the exact Pearson r at the three lags around it
    near = np.array(
        [pearson_at(int(lags[j])) if 0 <= j < lags.size else -np.inf for j in (i - 1, i, i + 1)]
    )
    lag = lags[i] + _parabolic_peak(near, 1) - 1
    offset = float(gr[0] + lag * dt_s - gs[0])
    rho = near[1] if np.isfinite(near[1]) else float("nan")
    return offset, rho


def estimate_alignment(
    rig_t: np.ndarray,
    rig_y: np.ndarray,
    sim_t: np.ndarray,
    sim_y: np.ndarray,
    *,
    dt_s: float = RASTER_DT_S,
    max_lag_s: float | None = None,
    windows: int = DRIFT_WINDOWS,
) -> Alignment:
    """Global offset, then the offsets of `windows` sim windows (spread over the part of the
    sim the rig trace overlaps) fitted by a line through (sim time, offset): slope = drift,
    intercept = offset at sim time 0. Drift 0 when fewer than 3 windows find a clear peak."""
    offset, rho = estimate_offset_s(rig_t, rig_y, sim_t, sim_y, dt_s=dt_s, max_lag_s=max_lag_s)
    gr, yr = _uniform(rig_t, rig_y, dt_s)
    gs, ys = _uniform(sim_t, sim_y, dt_s)
    first = int(np.clip(np.ceil((gr[0] - offset - gs[0]) / dt_s), 0, ys.size))
    last = int(np.clip(np.floor((gr[-1] - offset - gs[0]) / dt_s) + 1, first, ys.size))
    n_win = (last - first) // windows
    search = int(round(DRIFT_SEARCH_S / dt_s))
    centres, offsets, weights = [], [], []
    for w in range(windows):
        k0 = first + w * n_win
        window = ys[k0 : k0 + n_win]
        if n_win < 20 or np.std(window) <= 1e-9 * (1 + np.abs(window).max()):
            continue
        t_start = gs[k0]
        # rig index where this window starts under the global offset
        r0 = int(round((t_start + offset - gr[0]) / dt_s)) - search
        lo, hi = max(r0, 0), min(r0 + n_win + 2 * search, yr.size)
        if hi - lo < n_win + 2:
            continue
        r = _normalized_xcorr(yr[lo:hi], window)
        i = int(np.argmax(r))
        if not np.isfinite(r[i]) or r[i] < 0.5 or i in (0, r.size - 1):
            continue  # no clear peak inside the search range
        pos = _parabolic_peak(r, i)
        offsets.append(gr[0] + (lo + pos) * dt_s - t_start)
        centres.append(t_start + 0.5 * n_win * dt_s)
        weights.append(r[i])
    if len(offsets) >= 3:
        slope, intercept = np.polyfit(centres, offsets, 1, w=weights)
        return Alignment(float(intercept), float(slope * 1e6), rho)
    return Alignment(offset, 0.0, rho)


def frame_series(
    df: pd.DataFrame, time_col: str = "time_s"
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per column of a DataFrame: (time, values) of its finite samples."""
    t = df[time_col].to_numpy(dtype=np.float64)
    out = {}
    for name in df.columns:
        if name == time_col:
            continue
        y = pd.to_numeric(df[name], errors="coerce").to_numpy(dtype=np.float64)
        keep = np.isfinite(y) & np.isfinite(t)
        if keep.any():
            out[name] = (t[keep], y[keep])
    return out


def gap_threshold_s(t: np.ndarray, max_gap_s: float = MAX_GAP_S) -> float:
    """A silence longer than this is a gap: max_gap_s, or GAP_MEDIAN_FACTOR times the median
    of the signal's first GAP_MEDIAN_INTERVALS sample intervals (`t` sorted), whichever is
    longer. Only the first intervals count, so that a stream can fix it early."""
    d = np.diff(t[: GAP_MEDIAN_INTERVALS + 1])
    return max(max_gap_s, GAP_MEDIAN_FACTOR * float(np.median(d))) if d.size else max_gap_s


def resample_signal(
    t: np.ndarray, y: np.ndarray, grid: np.ndarray, kind: str, *, max_gap_s: float = MAX_GAP_S
) -> np.ndarray:
    """Values of (t, y) on `grid`: "float" interpolates, "int"/"enum" hold the previous
    sample; NaN outside the samples and inside gaps longer than the threshold."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    order = np.argsort(t, kind="stable")
    t, y = t[order], y[order]
    if t.size == 0:
        return np.full(grid.shape, np.nan)
    return raster_values(t, y, grid, kind, gap_threshold_s(t, max_gap_s))


def raster_values(
    t: np.ndarray, y: np.ndarray, grid: np.ndarray, kind: str, threshold_s: float
) -> np.ndarray:
    """`resample_signal` on time-sorted samples (at least one) with a given gap threshold:
    the part a stream (rigval.analysis.raster) applies to each stretch of samples."""
    idx = np.searchsorted(t, grid + TIME_EPS_S, side="right") - 1  # last sample at/before
    inside = (idx >= 0) & (grid <= t[-1] + TIME_EPS_S)
    nxt = np.clip(idx + 1, 0, t.size - 1)
    prev = np.clip(idx, 0, t.size - 1)
    span = t[nxt] - t[prev]
    at_sample = np.abs(grid - t[prev]) <= TIME_EPS_S
    ok = inside & ((span <= threshold_s) | at_sample)
    out = np.interp(grid, t, y) if kind == "float" else y[prev]
    return np.where(ok, out, np.nan)


def find_gaps(
    name: str, t: np.ndarray, *, max_gap_s: float = MAX_GAP_S, t0: float = 0.0
) -> list[dict]:
    """Intervals where a signal was silent longer than the gap threshold (times - t0)."""
    t = np.sort(np.asarray(t, dtype=np.float64))
    if t.size < 2:
        return []
    threshold = gap_threshold_s(t, max_gap_s)
    i = np.flatnonzero(np.diff(t) > threshold)
    return [{"signal": name, "start_s": float(t[k] - t0), "end_s": float(t[k + 1] - t0)} for k in i]


def resample_series(
    series: dict[str, tuple[np.ndarray, np.ndarray]],
    grid: np.ndarray,
    *,
    prefix: str = "",
    max_gap_s: float = MAX_GAP_S,
) -> pd.DataFrame:
    """Resample every (t, y) series onto `grid` with its canonical kind (unknown -> float)."""
    cols = {}
    for name, (t, y) in series.items():
        kind = resample_kind(name)
        cols[prefix + name] = resample_signal(t, y, grid, kind, max_gap_s=max_gap_s)
    return pd.DataFrame(cols, index=pd.RangeIndex(grid.size))
