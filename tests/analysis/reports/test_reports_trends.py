"""Repetition trends and tables of a session of two cycles with an incomplete last repetition:
grouped by cycle name, each trend series drawn where the blueprint's views look, the
incomplete repetition marked apart (not joined to the line)."""

from collections import defaultdict

import numpy as np
import pytest
from rerun.chunk import RrdReader

from rigval.analysis.reports import plots, tables, write_reports
from rigval.analysis.reports.panels import TRENDS

from .fake_result import make_result
from .svg_read import axis_map, find, move_points, parse, subpaths

CYCLES = ("udds", "hwfet", "udds", "hwfet", None)  # the last names none: the session's (udds)


def _segments() -> list[dict]:
    """Five 80 s repetitions alternating two cycles by hand; the fifth is incomplete."""
    return [
        {
            "repetition": k + 1,
            "start_s": 80.0 * k,
            "end_s": 80.0 * (k + 1),
            "complete": k < 4,
            "sim_complete": k < 4,
            **({"cycle": CYCLES[k]} if CYCLES[k] else {}),
            "distance_km": 0.6,
            "energy": {"rig": {"wh_per_km": 150.0 + k}, "sim": {"wh_per_km": 140.0 + k}},
            "soc_start_pct": 95.0 - k,
            "soc_end_pct": 94.0 - k,
            "battery_temp_end_c": 25.0 + k,
            "motor_temp_end_c": 40.0 + k,
            "phases": [{"name": "p1", "start_s": 80.0 * k, "end_s": 80.0 * k + 40}],
        }
        for k in range(5)
    ]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    result = make_result(duration_s=400.0)
    result.report["cycle"] = "udds"
    result.report["segments"] = _segments()
    out = tmp_path_factory.mktemp("trends")
    return result, write_reports(result, out, formats=("md", "rrd"))


def _entities(rrd) -> dict[str, dict]:
    """entity path -> its columns merged over the recording's chunks."""
    out: dict[str, dict] = defaultdict(dict)
    for chunk in RrdReader(rrd).stream():
        out[str(chunk.entity_path)].update(chunk.to_record_batch().to_pydict())
    return out


def _views(rrd) -> tuple[dict[str, list], str]:
    """{time-series view origin: its visible time ranges} and the time panel's timeline."""
    (bp,) = RrdReader(rrd).blueprints()
    by_id: dict[str, dict] = defaultdict(dict)
    timeline = None
    for chunk in RrdReader(rrd).stream(store=bp):
        d = chunk.to_record_batch().to_pydict()
        path = str(chunk.entity_path)
        if path == "/time_panel":
            timeline = d["TimePanelBlueprint:timeline"][0][0]
        elif path.startswith("/view/"):
            by_id[path.split("/")[2]].update(d)
    views = {
        d["ViewBlueprint:space_origin"][0][0]: d.get("VisibleTimeRanges:ranges", [[]])[0]
        for d in by_id.values()
        if d.get("ViewBlueprint:class_identifier") == [["TimeSeries"]]
    }
    return views, timeline


def test_repetition_and_phase_tables_group_by_cycle_name(written):
    result, outcome = written
    header, rows = tables.repetitions_table(result.report)
    assert header[:2] == ["cycle", "rep."]
    # udds first (first seen), its repetitions in order; a segment without `cycle` is the session's
    assert [(r[0], r[1]) for r in rows] == [
        ("udds", "1"), ("udds", "3"), ("udds", "5"), ("hwfet", "2"), ("hwfet", "4")]
    header, rows = tables.phases_table(result.report)
    assert header[:2] == ["cycle", "rep."]
    assert [(r[0], r[1]) for r in rows][-2:] == [("hwfet", "2"), ("hwfet", "4")]
    md = outcome.paths["md"].read_text()
    assert "| hwfet | 2 | 80 | 160 |" in md


def test_every_trend_series_lies_on_the_timeline_and_range_its_view_shows(written):
    _, outcome = written
    rrd = outcome.paths["rrd"]
    views, timeline = _views(rrd)
    # the viewer must not pick the timeline: on `repetition` the signal plots are empty
    assert timeline == "time"
    entities = _entities(rrd)
    for trend in TRENDS:
        origin = f"/{trend.path}"
        ((visible,),) = [views[origin]]
        assert visible["timeline"] == timeline
        series = [e for e in entities if e.startswith(origin + "/") and "Scalars:scalars" in
                  entities[e]]
        assert series, trend.path
        for entity in series:
            d = entities[entity]
            times_ns = [t.value for t in d[timeline]]
            assert all(visible["range"]["start"] <= t <= visible["range"]["end"]
                       for t in times_ns), entity
            # every value gets a marker: a series of one point still shows (a line needs two)
            assert d.get("SeriesPoints:markers"), entity


def test_series_are_split_by_cycle_and_the_incomplete_repetition_is_marked(written):
    _, outcome = written
    entities = _entities(outcome.paths["rrd"])

    def values(entity):
        return [v[0] for v in entities[entity]["Scalars:scalars"]]

    assert values("/trends/wh_per_km/udds/rig") == [150.0, 152.0]  # repetitions 1 and 3
    assert entities["/trends/wh_per_km/udds/rig"]["repetition"] == [1, 3]
    assert values("/trends/wh_per_km/hwfet/rig") == [151.0, 153.0]
    assert values("/trends/wh_per_km/hwfet/sim") == [141.0, 143.0]
    assert entities["/trends/wh_per_km/hwfet/rig"]["SeriesLines:names"] == [["rig hwfet"]]
    # repetition 5 (incomplete, the session's udds) is a cross on its own, named so; no line
    incomplete = entities["/trends/wh_per_km/udds/rig_incomplete"]
    assert [v[0] for v in incomplete["Scalars:scalars"]] == [154.0]
    assert incomplete["repetition"] == [5]
    assert incomplete["SeriesPoints:names"] == [["rig udds (incomplete repetition)"]]
    assert incomplete["SeriesPoints:markers"] == [[4]]  # MarkerShape.Cross
    assert "SeriesLines:names" not in incomplete
    assert values("/trends/soc/udds/rig_incomplete") == [90.0]


def test_one_cycle_sessions_keep_plain_legend_names(tmp_path):
    result = make_result(duration_s=400.0)
    result.report["cycle"] = "nedc"
    result.report["segments"] = [{k: v for k, v in s.items() if k != "cycle"} for s in _segments()]
    outcome = write_reports(result, tmp_path, formats=("rrd",))
    entities = _entities(outcome.paths["rrd"])
    assert entities["/trends/soc/nedc/rig"]["SeriesLines:names"] == [["rig"]]
    assert [v[0] for v in entities["/trends/soc/nedc/rig"]["Scalars:scalars"]] == [
        94.0, 93.0, 92.0, 91.0]


def test_html_trend_plots_draw_each_cycle_as_a_line_and_mark_the_incomplete_repetition():
    """The HTML report's trend figures group as report.rrd does: a line per source and cycle
    over its complete repetitions, the incomplete fifth as crosses alone (no jump)."""
    svgs = plots.trend_svgs(_segments(), "udds")
    assert set(svgs) == {t.path for t in TRENDS}
    root = parse(svgs["trends/wh_per_km"])
    fx, fy = axis_map(root, "x"), axis_map(root, "y")
    repetitions = [float(t.text) for g in find(root, "g", "x-ticks") for t in g if t.text]
    assert repetitions and all(v.is_integer() for v in repetitions)  # whole repetitions only
    lines = {p.get("data-label"): p for p in find(root, "path", "line")}
    assert set(lines) == {"rig udds", "rig hwfet", "simulation udds", "simulation hwfet"}

    def drawn(path) -> np.ndarray:
        (points,) = subpaths(path.get("d"))
        return np.column_stack([fx(points[:, 0]), fy(points[:, 1])])

    np.testing.assert_allclose(drawn(lines["rig udds"]), [[1, 150.0], [3, 152.0]], atol=0.02)
    np.testing.assert_allclose(drawn(lines["rig hwfet"]), [[2, 151.0], [4, 153.0]], atol=0.02)
    dashes = {label: p.get("stroke-dasharray") for label, p in lines.items()}
    assert dashes["rig udds"] != dashes["rig hwfet"] and dashes["rig udds"] == dashes[
        "simulation udds"]
    (cross,) = find(root, "path", "markers", data_label="rig udds (incomplete repetition)")
    assert cross.get("data-shape") == "x" and cross.get("fill") == "none"
    np.testing.assert_allclose([fx(c[0]) for c in move_points(cross.get("d"))], [5], atol=0.02)
    assert not find(root, "path", "line", data_label="rig udds (incomplete repetition)")
