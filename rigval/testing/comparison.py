"""Compare what the code under test sent with a reference, signal by signal, with rigval's
own metrics (ISO 18571, RMSE, max |error| with abs/rel tolerance, shift events, counts):
`compare(...) -> Comparison`, and `assert_matches(...)` that fails with every failing
signal, metric, limit, worst time and value."""

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rigval.acquisition.session_files import SessionFiles
from rigval.analysis.iso18571 import MIN_SAMPLES, iso18571
from rigval.analysis.metrics import error_metrics
from rigval.analysis.shift_events import detect_shifts, match_shifts
from rigval.base.errors import RigvalError
from rigval.testing import context
from rigval.testing.capture import Captured
from rigval.testing.criteria import GRADE_NAMES, SHIFT_MATCH_WINDOW_S, Limit, limits_for
from rigval.testing.references import Reference
from rigval.testing.signals import Signals, recording_signals

MAX_EVENT_LINES = 8  # shift events listed per failing signal
HOLD_SLACK_S = 1e-6  # a sample this close after a time counts as at it (float epoch s: ~0.24 us)


@dataclass
class Failure:
    """One signal failing one limit: what was measured, where it was worst (seconds
    since the reference's start) and the values there; `events` lists failing shifts."""

    signal: str
    metric: str
    limit: str
    measured: str
    worst_time_s: float | None = None
    actual: float | None = None
    reference: float | None = None
    events: list[str] = field(default_factory=list)

    def line(self) -> str:
        where = ""
        if self.worst_time_s is not None:
            where = f"; worst at t = {self.worst_time_s:.3f} s"
            if self.actual is not None:
                where += f": actual {self.actual:.6g}, reference {self.reference:.6g}"
        text = f"{self.signal}: {self.metric}: {self.measured} (limit: {self.limit}){where}"
        return "\n".join([text, *(f"    {e}" for e in self.events)])


@dataclass
class SignalResult:
    """One signal's figures (metric -> value) and its failures."""

    name: str
    figures: dict
    failures: list[Failure]
    time_s: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    actual: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    reference: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    shifts: object = field(repr=False, default=None)


@dataclass
class Comparison:
    """Per signal, its figures and failures; `notes` (e.g. a reference whose inputs
    changed) and the report written, if any."""

    reference_label: str
    results: dict[str, SignalResult]
    notes: list[str] = field(default_factory=list)
    report: dict[str, Path] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return not self.failures

    @property
    def failures(self) -> list[Failure]:
        return [f for r in self.results.values() for f in r.failures]

    def message(self) -> str:
        """What failed, one block per failing signal and metric."""
        bad = [r.name for r in self.results.values() if r.failures]
        head = (f"{len(bad)} of {len(self.results)} signal(s) do not match the reference "
                f"{self.reference_label}: {', '.join(bad)}" if bad else
                f"every signal matches the reference {self.reference_label}")
        lines = [head, *(f.line() for f in self.failures), *self.notes]
        if "html" in self.report:
            lines.append(f"report: {self.report['html']}")
        return "\n".join(lines)


def load_signals(source, dbc=None, names=None) -> Signals:
    """Signals of a capture, a recording (path or session) or Signals as they are."""
    if isinstance(source, Signals):
        return source
    if isinstance(source, Captured):
        return source.signals(dbc, names)
    if isinstance(source, Reference):
        source = source.path
    if isinstance(source, str | Path | SessionFiles):
        return recording_signals(source, dbc, names)
    raise RigvalError(f"compare: cannot read signals from a {type(source).__name__}")


def compare(actual, reference, *, signals: list[str] | None = None, criteria=None,
            dbc=None, report_dir: str | Path | None = None) -> Comparison:
    """Compare `actual` (a Captured, a recording, Signals) with `reference` (the same, or a
    `rigval_reference(...)`) on `signals` (default: every signal of `actual` that the
    reference has) under `criteria` (see criteria.limits_for). The report goes to
    `report_dir`, else, inside a pytest test, to its tmp dir (path in the JUnit XML)."""
    notes = []
    if isinstance(reference, Reference):
        notes = reference.prepare(actual)
    act = load_signals(actual, dbc, signals)
    ref = load_signals(reference, dbc, signals)
    names = _signal_names(act, ref, signals)
    limits = limits_for(criteria, names)
    results = {name: _compare_signal(name, act, ref, limits[name]) for name in names}
    label = str(getattr(reference, "path", None) or ref.label or "signals")
    comparison = Comparison(label, results, notes)
    context.write_report(comparison, report_dir)
    return comparison


def assert_matches(actual, reference, *, signals: list[str] | None = None, criteria=None,
                   dbc=None, report_dir: str | Path | None = None) -> Comparison:
    """`compare`, raising AssertionError with `Comparison.message()` when a limit fails."""
    comparison = compare(actual, reference, signals=signals, criteria=criteria, dbc=dbc,
                         report_dir=report_dir)
    if not comparison.passed:
        raise AssertionError(comparison.message())
    return comparison


def _signal_names(act: Signals, ref: Signals, signals: list[str] | None) -> list[str]:
    if signals is not None:
        for name in signals:
            act[name], ref[name]  # noqa: B018 - RigvalError names a missing signal
        return list(signals)
    names = [n for n in act.names() if "." not in n and n in ref]
    if not names:
        raise RigvalError(f"compare: {act.label or 'actual'} and {ref.label or 'reference'} "
                          "share no signal")
    return names


def _compare_signal(name: str, act: Signals, ref: Signals, limits: list[Limit]) -> SignalResult:
    """One signal: the actual held at the reference's sample times they share, then
    every limit checked."""
    (ta, ya), (tr, yr) = act[name], ref[name]
    origin = ref.origin_s
    result = SignalResult(name, {"samples_actual": int(ta.size),
                                 "samples_reference": int(tr.size)}, [])
    grid = _raster(ta, tr)
    if grid.size:
        result.time_s = grid - origin
        result.actual, result.reference = _held(ta, ya, grid), _held(tr, yr, grid)
    for limit in limits:
        check = _CHECKS[limit.metric]
        failure = check(result, limit, (ta - origin, ya), (tr - origin, yr))
        if failure is not None:
            result.failures.append(failure)
    return result


def _raster(ta: np.ndarray, tr: np.ndarray) -> np.ndarray:
    """The reference's sample times inside the span both signals cover."""
    if ta.size == 0 or tr.size == 0:
        return np.zeros(0)
    lo, hi = max(ta[0], tr[0]) - HOLD_SLACK_S, min(ta[-1], tr[-1]) + HOLD_SLACK_S
    return tr[(tr >= lo) & (tr <= hi)]


def _held(t: np.ndarray, y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The last value at or before each grid time (a CAN signal holds between frames);
    HOLD_SLACK_S absorbs the rounding of epoch seconds as float."""
    return y[np.clip(np.searchsorted(t, grid + HOLD_SLACK_S, side="right") - 1, 0, None)]


def _no_overlap(result: SignalResult, limit: Limit) -> Failure:
    return Failure(result.name, limit.metric, limit.text(),
                   "actual and reference share no time span")


def _check_max_abs(result: SignalResult, limit: Limit, *_):
    if result.time_s.size == 0:
        return _no_overlap(result, limit)
    err = np.abs(result.actual - result.reference)
    excess = err - (limit.abs + limit.rel * np.abs(result.reference))
    result.figures["max_abs_error"] = float(err.max())
    i = int(np.argmax(excess))
    if excess[i] <= 0:
        return None
    bad = int(np.count_nonzero(excess > 0))
    return Failure(result.name, "max_abs_error",
                   limit.text(), f"|error| up to {err.max():.6g}, {bad} sample(s) outside",
                   float(result.time_s[i]), float(result.actual[i]), float(result.reference[i]))


def _worst(result: SignalResult) -> int:
    return int(np.argmax(np.abs(result.actual - result.reference)))


def _check_rmse(result: SignalResult, limit: Limit, *_):
    if result.time_s.size == 0:
        return _no_overlap(result, limit)
    rmse = error_metrics(result.reference, result.actual)["rmse"]
    result.figures["rmse"] = rmse
    if rmse <= limit.max:
        return None
    i = _worst(result)
    return Failure(result.name, "rmse", limit.text(), f"rmse {rmse:.6g}", float(result.time_s[i]),
                   float(result.actual[i]), float(result.reference[i]))


def _check_iso(result: SignalResult, limit: Limit, *_):
    if result.time_s.size < MIN_SAMPLES:
        return _no_overlap(result, limit)
    rating = iso18571(result.time_s, result.reference, result.actual)
    result.figures.update(iso18571=rating.overall, iso18571_grade=rating.grade)
    if isinstance(limit.min, str):
        ok = GRADE_NAMES.index(rating.grade) <= GRADE_NAMES.index(limit.min)
    else:
        ok = rating.overall >= limit.min
    if ok:
        return None
    i = _worst(result)
    return Failure(result.name, "iso18571", limit.text(),
                   f"rating {rating.overall:.3f} ({rating.grade})", float(result.time_s[i]),
                   float(result.actual[i]), float(result.reference[i]))


def _check_count(result: SignalResult, limit: Limit, *_):
    n_act, n_ref = result.figures["samples_actual"], result.figures["samples_reference"]
    if abs(n_act - n_ref) <= limit.abs + limit.rel * n_ref:
        return None
    return Failure(result.name, "count", limit.text(),
                   f"{n_act} sample(s), the reference {n_ref}")


def _check_shifts(result: SignalResult, limit: Limit, act, ref):
    """Shift events of both (the value steps up or down, 0 = neutral skipped) over the span
    both cover, matched one to one; each must be matched within the timing tolerance."""
    if result.time_s.size == 0:
        return _no_overlap(result, limit)
    lo, hi = result.time_s[0], result.time_s[-1]
    mine, theirs = (e[(e["time_s"] >= lo) & (e["time_s"] <= hi)].reset_index(drop=True)
                    for e in (detect_shifts(*act), detect_shifts(*ref)))
    events = match_shifts(mine, theirs, window_s=max(SHIFT_MATCH_WINDOW_S, limit.timing_s))
    result.shifts = events
    off = events["offset_s"].to_numpy()
    late = np.isfinite(off) & (np.abs(off) > limit.timing_s)
    extra, missing = events["sim_time_s"].isna(), events["rig_time_s"].isna()
    result.figures.update(shifts_actual=len(mine), shifts_reference=len(theirs),
                          shift_max_offset_s=float(np.nanmax(np.abs(off))) if np.isfinite(
                              off).any() else None)
    bad = events[late | extra.to_numpy() | missing.to_numpy()]
    if bad.empty:
        return None
    lines, worst_t, worst_key = [], None, -1.0
    for row in bad.itertuples():
        what = f"{row.kind} {row.from_gear}->{row.to_gear}"
        if math.isnan(row.sim_time_s):
            lines.append(f"{what} at {row.rig_time_s:.3f} s: not in the reference")
            key, t = math.inf, row.rig_time_s
        elif math.isnan(row.rig_time_s):
            lines.append(f"{what} at {row.sim_time_s:.3f} s in the reference: missing")
            key, t = math.inf, row.sim_time_s
        else:
            lines.append(f"{what} at {row.sim_time_s:.3f} s in the reference: "
                         f"{row.offset_s:+.3f} s off")
            key, t = abs(row.offset_s), row.sim_time_s
        if key > worst_key:
            worst_key, worst_t = key, t
    more = len(lines) - MAX_EVENT_LINES
    lines = lines[:MAX_EVENT_LINES] + ([f"... and {more} more"] if more > 0 else [])
    measured = (f"{int(late.sum())} shift(s) off by more than {limit.timing_s:g} s, "
                f"{int(extra.sum())} extra, {int(missing.sum())} missing "
                f"(actual {len(mine)}, reference {len(theirs)} shifts)")
    return Failure(result.name, "shifts", limit.text(), measured, float(worst_t), events=lines)


_CHECKS = {"max_abs_error": _check_max_abs, "rmse": _check_rmse, "iso18571": _check_iso,
           "count": _check_count, "shifts": _check_shifts}
