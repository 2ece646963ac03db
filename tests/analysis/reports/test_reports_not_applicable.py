"""Criteria a session cannot be judged on (no simulation, no target trace, one gear) are
NOT_APPLICABLE with the reason; a metric missing for any other reason still FAILs; a session
with no criterion judged has not passed."""

import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest

from rigval.analysis.pipeline import analyze_frames
from rigval.analysis.reports.criteria import (
    FAIL,
    NOT_APPLICABLE,
    PASS,
    Criterion,
    evaluate,
    judge,
    load_criteria,
    metric_needs,
    parse_criteria,
    verdict,
    verdict_text,
)
from rigval.analysis.reports.junit_report import SessionResults, write_junit
from rigval.base.errors import RigvalError

NO_SIM = {"not_applicable": {"simulation": "no simulation: the session names no cycle"}}


@pytest.mark.parametrize(("metric", "needs"), [
    ("signals.vehicle_speed_kmh.iso18571.grade", ("simulation",)),
    ("range_vs_sim.difference_pct", ("simulation",)),
    ("energy.difference_pct", ("simulation",)),
    ("energy.rig.wh_per_km", ()),
    ("shifts.gear_agreement_pct", ("simulation", "gears")),
    ("shifts.rig_upshifts", ("gears",)),
    ("j2951.iwr_pct", ("target",)),
    ("speed_violations.count", ("target",)),
    ("range_km", ()),
])
def test_what_each_metric_needs_of_the_session(metric, needs):
    assert metric_needs(metric) == needs


def test_not_applicable_names_the_reason_and_other_missing_values_still_fail():
    grade = Criterion("grade_speed", "signals.vehicle_speed_kmh.iso18571.grade", "min_grade",
                      "good")
    result = judge(NO_SIM, grade)
    assert (result.status, result.measured) == (NOT_APPLICABLE, None)
    assert result.message == "no simulation: the session names no cycle"
    # the session has a simulation: a missing rating FAILs a required criterion as before
    assert judge({"not_applicable": {}}, grade).status == FAIL
    # a metric that needs nothing the session lacks is judged
    assert judge({**NO_SIM, "range_km": 120.0},
                 Criterion("range", "range_km", "min", 100.0)).status == PASS


def test_a_criterion_file_can_say_what_it_needs():
    (c,) = parse_criteria({"criterion": [{"name": "x", "metric": "custom.value", "max": 1,
                                          "needs": ["simulation"]}]})
    assert c.session_needs() == ("simulation",)
    assert judge(NO_SIM, c).status == NOT_APPLICABLE
    with pytest.raises(RigvalError, match=r"criterion\[0\]\.needs: a list of simulation"):
        parse_criteria({"criterion": [{"name": "x", "metric": "m", "max": 1,
                                       "needs": ["weather"]}]})


def test_the_verdict_says_what_was_judged():
    results = evaluate({**NO_SIM, "j2951": {"rmsse_kmh": 0.5, "iwr_pct": 1.0},
                        "speed_violations": {"count": 0}}, load_criteria())
    assert [r.status for r in results] == [PASS] * 3 + [NOT_APPLICABLE] * 8
    assert verdict(results) == PASS
    assert verdict_text(results) == ("PASS: 3 criteria judged, 8 not applicable: no simulation: "
                                     "the session names no cycle")
    nothing = evaluate({"not_applicable": {"simulation": "no simulation", "target": "no target",
                                           "gears": "one gear"}}, load_criteria())
    assert {r.status for r in nothing} == {NOT_APPLICABLE}
    assert verdict(nothing) == FAIL  # no criterion judged: not a PASS
    assert verdict_text(nothing) == ("FAIL: no criterion judged, 11 not applicable: no target; "
                                     "no simulation; one gear")


def test_junit_writes_not_applicable_as_skipped(tmp_path):
    results = evaluate(NO_SIM, [Criterion("g", "signals.soc_pct.iso18571.grade", "min_grade",
                                          "good")])
    path = write_junit(tmp_path / "j.xml", [SessionResults("s", results)])
    case = ET.parse(path).getroot().find(".//testcase")
    assert case.find("skipped").get("message") == "no simulation: the session names no cycle"
    assert case.find("failure") is None


def _rig(n: int = 600, gear: float | None = 1.0) -> pd.DataFrame:
    t = np.arange(n) * 0.1
    v = np.clip(t * 2.0, 0, 50)
    frame = pd.DataFrame({"time_s": t, "vehicle_speed_kmh": v, "motor_speed_rpm": v * 80,
                          "dc_current_a": np.full(n, 20.0), "dc_voltage_v": np.full(n, 380.0)})
    if gear is not None:
        frame["gear"] = gear
    return frame


def test_a_session_without_cycle_or_simulation_says_what_it_lacks():
    from rigval.sims.vehicle import load_vehicle

    result = analyze_frames(_rig(), None, vehicle=load_vehicle(None))
    assert result.report["not_applicable"] == {
        "simulation": "no simulation: the session names no cycle",
        "target": "no target speed trace"}
    statuses = {r.criterion.name: r.status for r in evaluate(result.report, load_criteria())}
    assert statuses["grade_vehicle_speed"] == NOT_APPLICABLE
    assert statuses["speed_rmsse"] == NOT_APPLICABLE
