"""The SVG chart module read back as a reader would: ticks are 1/2/5 x 10^n and cover the
data, drawn points are data points (within half a pixel) after M4 decimation, a one-sample
spike survives, NaN gaps break lines, steps hold until the next sample, text is escaped,
the output is deterministic."""

import math
import re

import numpy as np
import pytest

from rigval.analysis.reports.svg_axes import make_axis, nice_step
from rigval.analysis.reports.svg_chart import Chart
from rigval.analysis.reports.svg_marks import binned, m4_keep

from .hostile import HOSTILE, without_controls
from .svg_read import SVG_NS, axis_map, find, move_points, parse, subpaths, ticks


def _is_nice(step: float) -> bool:
    mantissa = step / 10 ** math.floor(math.log10(step) + 1e-9)
    return any(math.isclose(mantissa, m, rel_tol=1e-9) for m in (1, 2, 5))


@pytest.mark.parametrize(("lo", "hi"), [(0, 1370.0), (-0.3, 0.07), (312.4, 398.1),
                                        (-300, 300), (0.0, 1e-4), (1e6, 1.0000025e6), (5, 5)])
def test_ticks_are_nice_and_cover_the_data(lo, hi):
    chart = Chart(1000, 260, "t")
    chart.line([0.0, 1.0], [lo, hi], "#000")
    root = parse(chart.svg())
    values, px = ticks(root, "y")
    steps = np.diff(values)
    assert values.size >= 2 and np.allclose(steps, steps[0], rtol=1e-6) and _is_nice(steps[0])
    assert values[0] - steps[0] < lo and values[-1] + steps[0] > hi  # no gap a tick could fill
    assert np.all(np.diff(px) < 0)  # y grows upwards
    (frame,) = find(root, "rect", "frame")
    top, bottom = float(frame.get("y")), float(frame.get("y")) + float(frame.get("height"))
    assert np.all((px >= top - 0.05) & (px <= bottom + 0.05))  # every tick on the axis


def test_integer_axes_step_by_whole_numbers_and_labels_match_the_step():
    assert nice_step(3.0, 8, integer=True) == 1.0 and nice_step(3.0, 8) == 0.5
    axis = make_axis(-0.25, 0.25, 0, 400)  # about 4 intervals: 0.1 apart
    assert axis.labels == ("-0.2", "-0.1", "0.0", "0.1", "0.2")  # no "-0.0", one decimal


def _drawn_points(svg: str, cls: str = "line") -> tuple[list[np.ndarray], object, object]:
    root = parse(svg)
    (path,) = find(root, "path", cls)
    return subpaths(path.get("d")), axis_map(root, "x"), axis_map(root, "y")


def test_m4_keeps_a_one_sample_spike_and_maps_back_to_the_data():
    t = np.arange(200_000) * 0.01
    y = np.sin(t / 50.0)
    y[123_457] = 3.0  # one sample of 200 000: far below one pixel column wide
    chart = Chart(1000, 260, "spike")
    chart.line(t, y, "#000")
    (points,), fx, fy = _drawn_points(chart.svg(x_range=(t[0], t[-1])))
    assert len(points) <= 4 * 1000  # at most first/min/max/last per pixel column
    s_per_px, unit_per_px = abs(fx(1.0) - fx(0.0)), abs(fy(1.0) - fy(0.0))
    ts, vs = fx(points[:, 0]), fy(points[:, 1])
    # each drawn point is a sample: one lies within half a pixel of it along both axes
    lo = np.searchsorted(t, ts - 0.5 * s_per_px)
    hi = np.searchsorted(t, ts + 0.5 * s_per_px, side="right")
    off_px = [np.abs(y[a:b] - v).min() / unit_per_px for a, b, v in zip(lo, hi, vs, strict=True)]
    assert max(off_px) <= 0.5
    assert abs(vs.max() - 3.0) / unit_per_px <= 0.5  # the spike's peak is drawn


def test_m4_per_column_keeps_first_min_max_last_in_order():
    x = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 1.2, 1.5])
    y = np.array([5.0, 9.0, 1.0, 4.0, 6.0, 2.0, 2.5])
    keep, start = m4_keep(x, y)
    assert keep.tolist() == [0, 1, 2, 4, 5, 6] and start.tolist() == [True] + [False] * 5


def test_nan_gaps_break_the_line_and_all_nan_series_are_skipped():
    t = np.arange(100.0)
    y = np.where((t > 40) & (t < 60), np.nan, t % 7)
    chart = Chart(600, 200, "gaps")
    chart.line(t, y, "#000", "kept")
    chart.line(t, np.full(t.size, np.nan), "#f00", "all NaN")
    chart.line([], [], "#0f0", "empty")
    svg = chart.svg()
    runs, fx, _ = _drawn_points(svg)
    assert len(runs) == 2
    assert fx(runs[0][-1, 0]) == pytest.approx(40, abs=0.2)
    assert fx(runs[1][0, 0]) == pytest.approx(60, abs=0.2)
    assert "all NaN" not in svg and "empty" not in svg
    assert len(find(parse(svg), "path", "line")) == 1


def test_steps_hold_each_value_until_the_next_sample():
    chart = Chart(600, 200, "gear")
    chart.line([0, 1, 2, 3, 4], [1, 1, 2, 2, 3], "#000", step=True)
    (points,), fx, fy = _drawn_points(chart.svg(y_integer=True), "step")
    drawn = np.column_stack([fx(points[:, 0]), fy(points[:, 1])])
    np.testing.assert_allclose(drawn, [[0, 1], [2, 1], [2, 2], [4, 2], [4, 3]], atol=0.02)


def test_markers_filled_and_hollow_one_per_point():
    chart = Chart(600, 200, "m")
    chart.markers([1, 2, np.nan, 4], [1, 2, 3, 4], "#e6550d", "up", shape="^")
    chart.markers([1, 3], [2, 1], "#3182bd", "down", shape="v", filled=False, r_px=5.5)
    root = parse(chart.svg())
    (up,) = find(root, "path", "markers", data_label="up")
    (down,) = find(root, "path", "markers", data_label="down")
    assert "filled" in up.get("class") and up.get("fill") == "#e6550d"
    assert "hollow" in down.get("class") and down.get("fill") == "none"
    fx, fy = axis_map(root, "x"), axis_map(root, "y")
    centres = move_points(up.get("d"))
    np.testing.assert_allclose(fx(centres[:, 0]), [1, 2, 4], atol=0.02)
    np.testing.assert_allclose(fy(centres[:, 1]), [1, 2, 4], atol=0.02)
    assert len(move_points(down.get("d"))) == 2


def test_error_bars_span_the_interval():
    chart = Chart(500, 300, "ci")
    chart.error_bars([0, 1], [10.0, 20.0], [8.0, 15.0], [12.5, 21.0], "#000", "mean")
    root = parse(chart.svg())
    fy = axis_map(root, "y")
    (bars,) = find(root, "path", "errorbars")
    first = [c for c in bars.get("d").split("M")[1:]][::3]  # each bar: "x,lowVhigh" then caps
    spans = np.array([[float(v) for v in c.replace("V", ",").split(",")[1:]] for c in first])
    np.testing.assert_allclose(fy(spans), [[8.0, 12.5], [15.0, 21.0]], atol=0.02)


def test_dense_cloud_is_binned_once_per_occupied_cell():
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0, 30, 27_000), rng.uniform(0, 30, 27_000)
    left, top, count = binned(x, y, 3.0)
    assert count.sum() == 27_000 and len(left) == 100  # 10 x 10 cells of 3 px, all occupied
    inside = ((x[:, None] >= left) & (x[:, None] < left + 3) &
              (y[:, None] >= top) & (y[:, None] < top + 3))
    assert np.all(inside.sum(axis=1) == 1)  # every point in exactly one drawn cell


def test_text_is_escaped_and_output_deterministic():
    def draw() -> str:
        chart = Chart(800, 300, HOSTILE[0], HOSTILE[1], HOSTILE[6])
        for i, name in enumerate(HOSTILE[:4]):
            chart.line(np.arange(10.0), np.arange(10.0) * i, "#000", name)
        return chart.svg()

    svg = draw()
    assert svg == draw()
    root = parse(svg)  # well-formed: no value opened an element
    tags = {el.tag.removeprefix(f"{{{SVG_NS}}}") for el in root.iter()}
    assert tags <= {"svg", "title", "rect", "text", "path", "g"}
    texts = [t.text for t in root.iter(f"{{{SVG_NS}}}text")]
    assert HOSTILE[0] in texts and HOSTILE[1] in texts and without_controls(HOSTILE[6]) in texts
    labels = [p.get("data-label") for p in find(root, "path", "line")]
    # as XML reads an attribute: line breaks normalised to spaces
    assert labels == [re.sub(r"\r\n|[\r\n]", " ", without_controls(h)) for h in HOSTILE[:4]]
    assert not [k for el in root.iter() for k in el.attrib if k.startswith("on")]
