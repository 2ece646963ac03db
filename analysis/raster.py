"""Signals rastered while they stream in: the alignment's resampling (rigval.analysis.align:
floats interpolate, int/enum hold, NaN in gaps) applied piece by piece as a long session is
decoded, so that memory follows the 10 Hz raster, not the native samples.

Rastering in pieces gives exactly `align.resample_signal` of the whole signal on the grid
k * dt_s (k = 0, 1, ...) from the origin: a grid point is fixed once a later sample is
known, and the samples it needs stay held. Pieces of one signal must come in time order
(each sorted here), as the session's time-ordered slices give them
(`rigval.acquisition.session_samples`); a piece that starts before what is already rastered
is a ValueError.
"""

from collections.abc import Hashable, Iterable
from dataclasses import dataclass, field

import numpy as np

from rigval.analysis import align


@dataclass
class Raster:
    """Signals on one grid: time_s = k * dt_s from the origin (the first sample of any
    signal), a column per signal (NaN outside its samples and in its gaps), its gaps
    (`align.find_gaps` entries) and its native sample count."""

    time_s: np.ndarray
    columns: dict[Hashable, np.ndarray]
    gaps: dict[Hashable, list[dict]] = field(default_factory=dict)
    samples: dict[Hashable, int] = field(default_factory=dict)

    def series(self, key: Hashable) -> tuple[np.ndarray, np.ndarray]:
        """(time_s, values) of the finite raster values of one signal."""
        y = self.columns[key]
        ok = np.isfinite(y)
        return self.time_s[ok], y[ok]


class _Signal:
    """One signal's stream: the samples still needed, and the raster values fixed so far."""

    def __init__(self, name: str, kind: str, dt_s: float, max_gap_s: float):
        self.name, self.kind, self.dt_s, self.max_gap_s = name, kind, dt_s, max_gap_s
        self.t = np.empty(0)
        self.y = np.empty(0)
        self.threshold_s: float | None = None  # fixed from the first intervals
        self.done = 0  # grid points fixed
        self.parts: list[np.ndarray] = []
        self.gaps: list[dict] = []
        self.samples = 0
        self.last_s = -np.inf

    def add(self, t: np.ndarray, y: np.ndarray) -> None:
        if not t.size:
            return
        if (t[1:] < t[:-1]).any():
            order = np.argsort(t, kind="stable")
            t, y = t[order], y[order]
        if t[0] < self.last_s:
            raise ValueError(f"{self.name}: samples at {t[0]:.3f} s after {self.last_s:.3f} s")
        self.last_s = float(t[-1])
        self.samples += t.size
        self.t = np.concatenate([self.t, t])
        self.y = np.concatenate([self.y, y])
        if self.threshold_s is None and self.t.size > align.GAP_MEDIAN_INTERVALS:
            self.threshold_s = align.gap_threshold_s(self.t, self.max_gap_s)
        if self.threshold_s is not None:
            self._fix(self._fixable())

    def _fixable(self) -> int:
        """Grid points before the last held sample (less TIME_EPS_S): no later sample can
        change them."""
        limit = self.t[-1] - align.TIME_EPS_S
        k = max(int(np.ceil(limit / self.dt_s)), self.done) if limit > 0 else self.done
        while k > self.done and (k - 1) * self.dt_s >= limit:
            k -= 1
        while k * self.dt_s < limit:
            k += 1
        return k

    def _fix(self, upto: int) -> None:
        if upto > self.done:
            grid = np.arange(self.done, upto) * self.dt_s
            self.parts.append(align.raster_values(self.t, self.y, grid, self.kind,
                                                  self.threshold_s))
            self.done = upto
        # keep from the last sample at or before the next grid point: it brackets that point
        keep = max(int(np.searchsorted(self.t, upto * self.dt_s, side="right")) - 1, 0)
        self._gaps(self.t[: keep + 1])
        self.t, self.y = self.t[keep:], self.y[keep:]

    def _gaps(self, t: np.ndarray) -> None:
        i = np.flatnonzero(np.diff(t) > self.threshold_s)
        self.gaps += [{"signal": self.name, "start_s": float(t[k]), "end_s": float(t[k + 1])}
                      for k in i]

    def finish(self, n_grid: int) -> np.ndarray:
        """Every grid point up to n_grid (NaN past the signal's last sample)."""
        if self.t.size:
            if self.threshold_s is None:
                self.threshold_s = align.gap_threshold_s(self.t, self.max_gap_s)
            if n_grid > self.done:
                grid = np.arange(self.done, n_grid) * self.dt_s
                self.parts.append(align.raster_values(self.t, self.y, grid, self.kind,
                                                      self.threshold_s))
                self.done = n_grid
            self._gaps(self.t)
            self.t = self.y = np.empty(0)
        if n_grid > self.done:
            self.parts.append(np.full(n_grid - self.done, np.nan))
        out = np.concatenate(self.parts) if self.parts else np.empty(0)
        self.parts = []
        return out[:n_grid]


class StreamRaster:
    """Raster signals from pieces of samples (times in ns or s, any origin), signal by
    signal in time order. The origin is the earliest sample of the pieces added before
    the first `start()` that finds some (or `finish`); until then pieces are held, so a
    caller starts after a first slice of every source has come in."""

    def __init__(self, kinds: dict[Hashable, str] | None = None, *, dt_s: float = align.RASTER_DT_S,
                 max_gap_s: float = align.MAX_GAP_S, ns: bool = True,
                 origin: float | int | None = None):
        self.kinds = kinds or {}
        self.dt_s, self.max_gap_s, self.ns = dt_s, max_gap_s, ns
        self.origin = origin  # given: no pieces held
        self._held: list[tuple[Hashable, np.ndarray, np.ndarray]] = []
        self._signals: dict[Hashable, _Signal] = {}

    def add(self, key: Hashable, t: np.ndarray, y: np.ndarray) -> None:
        if self.origin is None:
            self._held.append((key, t, y))
            return
        signal = self._signals.get(key)
        if signal is None:
            kind = self.kinds.get(key, "float")
            signal = self._signals[key] = _Signal(_label(key), kind, self.dt_s, self.max_gap_s)
        t_s = (t - self.origin) / 1e9 if self.ns else np.asarray(t, np.float64) - self.origin
        signal.add(t_s, np.asarray(y, np.float64))

    def start(self) -> None:
        """Fix the origin at the earliest sample held, and raster what was held (nothing
        held yet: still waiting; a caller may call this after every slice)."""
        firsts = [t.min() for _, t, _ in self._held if t.size]
        if self.origin is not None or not firsts:
            return
        self.origin = min(firsts)
        held, self._held = self._held, []
        for key, t, y in held:
            self.add(key, t, y)

    def finish(self) -> Raster:
        """The raster of everything added: the grid ends at the last sample of any signal."""
        self.start()
        ends = [s.last_s for s in self._signals.values() if s.samples]
        end = max(ends) if ends else 0.0
        n_grid = int(np.floor(end / self.dt_s + 1e-9)) + 1 if ends else 0
        columns = {key: s.finish(n_grid) for key, s in self._signals.items()}
        gaps = {key: s.gaps for key, s in self._signals.items()}
        samples = {key: s.samples for key, s in self._signals.items()}
        return Raster(np.arange(n_grid) * self.dt_s, columns, gaps, samples)


def _label(key: Hashable) -> str:
    return key[-1] if isinstance(key, tuple) else str(key)


def raster_series(series: Iterable[tuple[Hashable, np.ndarray, np.ndarray]],
                  kinds: dict[Hashable, str] | None = None) -> Raster:
    """The raster of whole signals given as (key, time_s, values): each one piece."""
    stream = StreamRaster(kinds, ns=False)
    for key, t, y in series:
        stream.add(key, np.asarray(t, np.float64), y)
    return stream.finish()
