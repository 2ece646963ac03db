"""report.html's figures, read back from their SVG: traces map back to the aligned frame,
one marker per shift event (rig filled, sim hollow), the operating points over the shaded
efficiency map with its contours, and no matplotlib anywhere in write_reports."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from rigval.analysis.operating_points import point_cloud
from rigval.analysis.reports.panels import PANELS, shift_events
from rigval.analysis.reports.plots import SERIES_PX, all_figures, time_series_svg

from .svg_read import axis_map, find, move_points, parse, subpaths

ROOT = Path(__file__).resolve().parents[3]
RECT = re.compile(r"M(-?[\d.]+),(-?[\d.]+)H(-?[\d.]+)V(-?[\d.]+)H-?[\d.]+z")


def test_every_panel_and_the_map_are_svg_of_the_stated_size(fake_result):
    r = fake_result
    figures = all_figures(r.aligned, r.shifts, r.operating_points)
    assert list(figures) == [p.path for p in PANELS] + ["operating_points"]
    for svg in figures.values():
        root = parse(svg)
        w, h = root.get("width"), root.get("height")
        assert root.get("viewBox") == f"0 0 {w} {h}" and "max-width:100%" in root.get("style")
    root = parse(figures["speed"])
    assert (int(root.get("width")), int(root.get("height"))) == SERIES_PX
    assert all_figures(r.aligned, r.shifts, r.operating_points) == figures  # deterministic


def test_a_panel_without_data_is_left_out(fake_result):
    r = fake_result
    figures = all_figures(r.aligned.drop(columns=["rig.soc_pct", "sim.soc_pct"]), r.shifts)
    assert "soc" not in figures and "speed" in figures


def test_speed_traces_map_back_to_the_aligned_frame(fake_result):
    r = fake_result
    panel = next(p for p in PANELS if p.path == "speed")
    root = parse(time_series_svg(r.aligned, panel, r.shifts))
    fx, fy = axis_map(root, "x"), axis_map(root, "y")
    px_s, px_unit = 1 / abs(fx(1.0) - fx(0.0)), 1 / abs(fy(1.0) - fy(0.0))
    t = r.aligned["time_s"].to_numpy()
    for label, column in (("target", "target_speed_kmh"), ("rig", "rig.vehicle_speed_kmh"),
                          ("simulation", "sim.vehicle_speed_kmh")):
        (path,) = find(root, "path", "line", data_label=label)
        (points,) = subpaths(path.get("d"))
        # the samples drawn: 0.1 s (0.3 px) apart, each point rounded to 0.1 px
        idx = np.clip(np.rint((fx(points[:, 0]) - t[0]) / 0.1).astype(int), 0, t.size - 1)
        assert np.all(np.abs(fx(points[:, 0]) - t[idx]) * px_s <= 0.5)
        values = r.aligned[column].to_numpy()[idx]
        assert np.all(np.abs(fy(points[:, 1]) - values) * px_unit <= 0.5)
        assert abs(fx(points[[0, -1], 0]) - t[[0, -1]]).max() * px_s <= 0.1  # end to end


def test_gear_panel_marks_each_shift_once_rig_filled_sim_hollow(fake_result):
    r = fake_result
    panel = next(p for p in PANELS if p.signal == "gear")
    root = parse(time_series_svg(r.aligned, panel, r.shifts))
    fx, fy = axis_map(root, "x"), axis_map(root, "y")
    assert [float(v) for v in _y_tick_labels(root)] == [1.0, 2.0]  # whole gears only
    assert len(find(root, "path", "step")) == 2
    for src, label, fill in (("rig", "rig", "filled"), ("sim", "simulation", "hollow")):
        events = shift_events(r.shifts, src, r.aligned)
        for kind, shape in (("up", "^"), ("down", "v")):
            sel = events[events["kind"] == kind]
            (path,) = find(root, "path", "markers", data_label=f"{label} {kind}-shift")
            assert fill in path.get("class").split() and path.get("data-shape") == shape
            centres = move_points(path.get("d"))
            assert len(centres) == len(sel) > 0
            np.testing.assert_allclose(fx(centres[:, 0]), sel["time_s"], atol=0.05)
            np.testing.assert_allclose(fy(centres[:, 1]), sel["gear"], atol=0.01)


def _y_tick_labels(root) -> list[str]:
    (group,) = find(root, "g", "y-ticks")
    return [t.text for t in group if t.text]


def _cells(group, fx, fy) -> tuple[np.ndarray, np.ndarray]:
    """(n, 4) [x0, x1, y_a, y_b] data bounds of each rectangle of a density group, and the
    fill opacity each is drawn with."""
    bounds, opacity = [], []
    for path in find(group, "path"):
        for x0, y0, x1, y1 in RECT.findall(path.get("d")):
            bounds.append([fx(float(x0)), fx(float(x1)), fy(float(y0)), fy(float(y1))])
            opacity.append(float(path.get("fill-opacity")))
    return np.array(bounds), np.array(opacity)


def test_operating_points_binned_over_the_shaded_map(fake_result):
    r = fake_result
    root = parse(all_figures(r.aligned, r.shifts, r.operating_points)["operating_points"])
    fx, fy = axis_map(root, "x"), axis_map(root, "y")
    for src, label in (("rig", "rig"), ("sim", "simulation")):
        (group,) = find(root, "g", "density", data_label=label)
        cells, opacity = _cells(group, fx, fy)
        pts = point_cloud(r.aligned, src)
        tx, ty = 0.1 * abs(fx(1.0) - fx(0.0)), 0.1 * abs(fy(1.0) - fy(0.0))  # 0.1 px
        inside = ((pts[:, :1] >= cells[:, 0] - tx) & (pts[:, :1] <= cells[:, 1] + tx)
                  & (pts[:, 1:] >= cells[:, 3] - ty) & (pts[:, 1:] <= cells[:, 2] + ty))
        assert inside.any(axis=1).all()  # every point is drawn, in one cell or on a border
        count = inside.sum(axis=0)
        assert np.all(count >= 1) and len(cells) < len(pts)  # cells of points, not points
        order = np.argsort(count, kind="stable")
        assert np.all(np.diff(opacity[order]) >= -0.16)  # denser is not lighter (by a step)
        assert opacity.min() == 0.2 and opacity.max() > 0.5  # lone points faint, crowds dark
    eff = r.operating_points.efficiency_map.efficiency
    levels = [float(p.get("data-level")) for p in find(root, "path") if p.get("data-level")]
    assert levels and max(levels) < np.nanmax(eff) and levels == sorted(levels)
    assert find(root, "g", "cells") and find(root, "g", "color-bar")
    (zero,) = find(root, "path", "hline")
    assert abs(fy(float(zero.get("d").split(",")[1].split("H")[0]))) < 0.05 * abs(fy(1) - fy(0))


def test_write_reports_imports_no_matplotlib(tmp_path):
    code = (
        "import json, sys\n"
        "from tests.analysis.reports.fake_result import make_result\n"
        "from rigval.analysis.reports import write_reports\n"
        f"outcome = write_reports(make_result(60.0), {str(tmp_path)!r})\n"
        "print(json.dumps([sorted(outcome.paths), 'matplotlib' in sys.modules]))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, check=True)
    paths, matplotlib = json.loads(done.stdout.strip().splitlines()[-1])
    assert paths == ["html", "json", "md", "rrd"] and matplotlib is False
    assert (tmp_path / "report.html").read_text().count("<svg ") == len(PANELS) + 1
