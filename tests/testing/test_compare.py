"""compare / assert_matches on hand-made signals: each metric's verdict, worst point and
message, and the criteria's one-line errors."""

import numpy as np
import pytest

from rigval.base.errors import RigvalError
from rigval.testing import Signals, assert_matches, compare

T0 = 1_767_261_600.0  # epoch seconds: time zero of the reference
T = T0 + np.arange(0, 20.0, 0.1)


def signals(**series) -> Signals:
    return Signals({k: (T, np.asarray(v, float)) for k, v in series.items()}, T0)


def test_max_abs_error_with_abs_and_rel_tolerance_names_the_worst_point():
    ref = np.linspace(0, 10, T.size)
    act = ref.copy()
    act[50] += 0.5  # t = 5.0 s, reference 2.5126: outside 0.2 + 0.1 x 2.51
    act[150] += 0.9  # t = 15.0 s, reference 7.5377: inside 0.2 + 0.1 x 7.54
    comparison = compare(signals(v=act), signals(v=ref),
                         criteria={"v": {"max_abs_error": {"abs": 0.2, "rel": 0.1}}})
    (failure,) = comparison.failures
    assert (failure.signal, failure.metric) == ("v", "max_abs_error")
    assert failure.worst_time_s == pytest.approx(5.0)
    assert (failure.actual, failure.reference) == (act[50], ref[50])
    assert "1 sample(s) outside" in failure.measured
    assert compare(signals(v=act), signals(v=ref),
                   criteria={"max_abs_error": {"abs": 0.9}}).passed


def test_rmse_and_iso18571():
    ref = np.sin(np.arange(T.size) / 10)
    worse = compare(signals(v=ref + 0.5), signals(v=ref), criteria={"rmse": 0.4})
    assert worse.failures[0].measured == "rmse 0.5"
    same = compare(signals(v=ref), signals(v=ref), criteria={"iso18571": "excellent", "rmse": 0})
    assert same.passed and same.results["v"].figures["iso18571_grade"] == "excellent"
    noisy = compare(signals(v=-ref), signals(v=ref), criteria={"iso18571": "fair"})
    assert noisy.failures[0].metric == "iso18571" and "(poor)" in noisy.failures[0].measured


def test_shifts_within_the_timing_tolerance():
    ref = np.where(np.arange(T.size) >= 100, 2, 1)  # 10.0 s
    late = np.where(np.arange(T.size) >= 103, 2, 1)  # 10.3 s
    assert compare(signals(g=late), signals(g=ref), criteria={"shifts": 0.5}).passed
    too_late = compare(signals(g=late), signals(g=ref), criteria={"shifts": 0.2})
    (failure,) = too_late.failures
    assert failure.events == ["up 1->2 at 10.000 s in the reference: +0.300 s off"]
    assert failure.worst_time_s == pytest.approx(10.0)
    none = compare(signals(g=np.ones(T.size)), signals(g=ref), criteria={"shifts": 0.5})
    assert none.failures[0].events == ["up 1->2 at 10.000 s in the reference: missing"]


def test_count_and_the_default_exact_comparison():
    ref = signals(v=np.arange(T.size))
    short = Signals({"v": (T[:150], np.arange(150.0))}, T0)
    assert compare(short, ref, criteria={"count": 10}).failures[0].measured == (
        "150 sample(s), the reference 200")
    assert compare(short, ref, criteria={"count": {"rel": 0.25}}).passed
    assert compare(ref, ref).passed  # default: exact values on the shared span
    off = signals(v=np.arange(T.size) + 1e-9)
    with pytest.raises(AssertionError, match=r"v: max_abs_error: .*limit: \|actual - reference\| <= 0\)"):
        assert_matches(off, ref)


@pytest.mark.parametrize(("criteria", "error"), [
    ({"v": {"rmse_max": 1}}, "criteria.v.rmse_max: unknown metric"),
    ({"v": {"rmse": -1}}, "criteria.v.rmse: must be a number >= 0"),
    ({"w": {"rmse": 1}}, "criteria: 'w' is not a compared signal"),
    ({"iso18571": "great"}, "grade 'great' is none of excellent, good, fair, poor"),
    ({"max_abs_error": {"abs": 1, "tol": 2}}, "unknown key 'tol'"),
])
def test_bad_criteria_are_one_line_errors(criteria, error):
    with pytest.raises(RigvalError, match=error):
        compare(signals(v=np.zeros(T.size)), signals(v=np.zeros(T.size)), criteria=criteria)


def test_an_unknown_signal_is_named():
    with pytest.raises(RigvalError, match=r"no signal 'x' \(has: v\)"):
        compare(signals(v=np.zeros(T.size)), signals(v=np.zeros(T.size)), signals=["x"])
