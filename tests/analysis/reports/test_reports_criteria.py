"""Acceptance criteria: loading, validation errors naming the key, PASS/FAIL/SKIP by hand."""

import pytest

from rigval.analysis.reports.criteria import (
    FAIL,
    PASS,
    SKIP,
    Criterion,
    judge,
    load_criteria,
    lookup,
    parse_criteria,
    verdict,
)
from rigval.base.errors import RigvalError

REPORT = {
    "j2951": {"rmsse_kmh": 1.3, "iwr_pct": -2.5},
    "signals": {"vehicle_speed_kmh": {"iso18571": {"grade": "fair"}}},
    "speed_violations": {"count": 0, "violations": []},
    "energy": {"difference_pct": -7.0},
    "nan_value": None,
}


def test_default_criteria_load_and_cover_the_issue():
    criteria = load_criteria()
    metrics = {c.metric for c in criteria}
    assert "j2951.rmsse_kmh" in metrics
    assert "range_vs_sim.difference_pct" in metrics
    assert any(c.kind == "min_grade" for c in criteria)
    assert len({c.name for c in criteria}) == len(criteria)


@pytest.mark.parametrize(
    ("kind", "limit", "value", "status"),
    [
        ("max", 1.3, 1.3, PASS),  # the limit itself passes
        ("max", 1.2, 1.3, FAIL),
        ("min", 1.3, 1.3, PASS),
        ("abs_max", 7.0, -7.0, PASS),
        ("abs_max", 6.9, -7.0, FAIL),
        ("between", (-2.0, 4.0), -2.5, FAIL),
        ("between", (-3.0, 4.0), -2.5, PASS),
    ],
)
def test_numeric_limits(kind, limit, value, status):
    c = Criterion("c", "x", kind, limit)
    r = judge({"x": value}, c)
    assert r.status == status
    assert r.measured == value


def test_grades_are_ordered():
    report = {"g": "fair"}
    assert judge(report, Criterion("c", "g", "min_grade", "fair")).status == PASS
    assert judge(report, Criterion("c", "g", "min_grade", "poor")).status == PASS
    assert judge(report, Criterion("c", "g", "min_grade", "good")).status == FAIL
    assert judge({"g": "mediocre"}, Criterion("c", "g", "min_grade", "poor")).status == FAIL


def test_missing_metric_fails_unless_optional():
    assert judge(REPORT, Criterion("c", "j2951.nope", "max", 1.0)).status == FAIL
    assert judge(REPORT, Criterion("c", "nan_value", "max", 1.0)).status == FAIL
    skipped = judge(REPORT, Criterion("c", "j2951.nope", "max", 1.0, required=False))
    assert skipped.status == SKIP
    assert "not available" in skipped.message


def test_lists_count_their_items():
    assert lookup(REPORT, "speed_violations.violations") == 0
    assert lookup({"a": [1, 2, 3]}, "a") == 3


def test_verdict_fails_on_any_fail_not_on_skip():
    ok = judge({"x": 1.0}, Criterion("a", "x", "max", 2.0))
    skip = judge({}, Criterion("b", "x", "max", 2.0, required=False))
    bad = judge({"x": 3.0}, Criterion("c", "x", "max", 2.0))
    assert verdict([ok, skip]) == PASS
    assert verdict([ok, skip, bad]) == FAIL


def test_file_round_trip(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('[[criterion]]\nname = "rmsse"\nmetric = "j2951.rmsse_kmh"\nmax = 1.0\n')
    (c,) = load_criteria(p)
    assert (c.name, c.metric, c.kind, c.limit, c.required) == (
        "rmsse",
        "j2951.rmsse_kmh",
        "max",
        1.0,
        True,
    )
    assert judge(REPORT, c).status == FAIL


@pytest.mark.parametrize(
    ("entry", "needle"),
    [
        ({"name": "a", "metric": "x", "max": 1, "maxx": 2}, "'maxx'"),
        ({"name": "a", "metric": "x"}, "exactly one of"),
        ({"name": "a", "metric": "x", "max": 1, "min": 0}, "exactly one of"),
        ({"name": "a", "metric": "x", "min_grade": "great"}, "min_grade"),
        ({"name": "a", "metric": "x", "between": [4, -2]}, "between"),
        ({"name": "a", "metric": "x", "max": "1.3"}, ".max"),
        ({"name": "a", "metric": "x", "max": True}, ".max"),
        ({"name": "a", "metric": "x", "abs_max": -1}, "abs_max"),
        ({"name": "a", "metric": "x..y", "max": 1}, ".metric"),
        ({"metric": "x", "max": 1}, ".name"),
        ({"name": "a", "metric": "x", "max": 1, "required": "yes"}, ".required"),
    ],
)
def test_bad_entries_name_the_key(entry, needle):
    with pytest.raises(RigvalError, match="criterion\\[0\\]") as exc:
        parse_criteria({"criterion": [entry]}, "f.toml")
    assert needle in str(exc.value)
    assert str(exc.value).startswith("f.toml")


def test_bad_documents(tmp_path):
    with pytest.raises(RigvalError, match="not found"):
        load_criteria(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[[criterion]\n")
    with pytest.raises(RigvalError, match="not valid TOML"):
        load_criteria(bad)
    with pytest.raises(RigvalError, match="'limits'"):
        parse_criteria({"limits": {}}, "f.toml")
    with pytest.raises(RigvalError, match="no \\[\\[criterion\\]\\]"):
        parse_criteria({}, "f.toml")
    dup = {
        "criterion": [
            {"name": "a", "metric": "x", "max": 1},
            {"name": "a", "metric": "y", "max": 1},
        ]
    }
    with pytest.raises(RigvalError, match="duplicate name 'a'"):
        parse_criteria(dup, "f.toml")
