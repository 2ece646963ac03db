"""The HTML report's figures as inline SVG text (`svg_chart`), drawn in the calling process
with numpy alone: the time-series panels, the operating points over the efficiency map and
the repetition trends."""

import numpy as np
import pandas as pd

from rigval.analysis.operating_points import OperatingPoints, drawn_map, point_cloud

from .panels import (
    COLORS,
    LABELS,
    PANELS,
    SOURCES,
    TRENDS,
    Panel,
    shift_events,
    traces,
    trend_series,
)
from .svg_chart import Chart, hex_color

SERIES_PX = (1000, 260)  # a time-series panel, as the 10 x 2.6 in PNG at 100 dpi was
MAP_PX = (700, 460)
TREND_PX = (600, 260)
# Efficiency levels drawn as contour lines (those below the map's best value).
CONTOUR_LEVELS = (0.7, 0.8, 0.85, 0.9, 0.93, 0.95)
_CYCLE_STYLES = ("-", "--", ":", "-.")  # one line style per cycle name, in order of appearance


def color(key: str) -> str:
    """The panel colour of `key` (rig, sim, target) as #rrggbb."""
    return hex_color(COLORS[key])


def time_series_svg(
    aligned: pd.DataFrame, panel: Panel, shifts: pd.DataFrame | None = None
) -> str | None:
    """One panel's target/rig/sim traces over time (shift markers on the gear panel); None if
    no data."""
    series = traces(aligned, panel)
    if not series:
        return None
    t = aligned["time_s"].to_numpy(dtype=np.float64)
    gear = panel.signal == "gear"
    chart = Chart(*SERIES_PX, panel.title, "time from test start (s)", margins_px=(58, 10, 34))
    for key, values in series.items():
        chart.line(t, values, color(key), LABELS[key], width_px=1.4 if key == "target" else 0.9,
                   step=gear)
    if gear:
        _shift_markers(chart, aligned, shifts)
    if chart.empty:
        return None
    return chart.svg(x_range=(float(t[0]), float(t[-1])), y_integer=gear)


def time_series_svgs(
    aligned: pd.DataFrame, shifts: pd.DataFrame | None, panels: tuple[Panel, ...] = PANELS
) -> dict[str, str]:
    """{panel path: SVG} of each of `panels` with data."""
    drawn = {p.path: time_series_svg(aligned, p, shifts) for p in panels}
    return {path: svg for path, svg in drawn.items() if svg is not None}


def _shift_markers(chart: Chart, aligned: pd.DataFrame, shifts: pd.DataFrame | None) -> None:
    """Up/down-shift markers of rig (filled) and sim (hollow, larger: both show when they
    coincide) at the gear after each shift."""
    for src in SOURCES:
        events = shift_events(shifts, src, aligned)
        for kind, shape in (("up", "^"), ("down", "v")):
            sel = events[events["kind"] == kind]
            if not sel.empty:
                hollow = src == "sim"
                chart.markers(sel["time_s"], sel["gear"], color(src),
                              f"{LABELS[src]} {kind}-shift", shape=shape, filled=not hollow,
                              r_px=5.5 if hollow else 3.5)


def _grey_levels(best: float) -> tuple[np.ndarray, list[str]]:
    """Level edges from 0.5 (or below) to the map's best efficiency and their greys, light
    to dark as matplotlib's 'Greys' at half opacity."""
    edges = np.array([0.0, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.93, 0.95, 1.0])
    edges = edges[: max(int(np.searchsorted(edges, best, side="left")), 1) + 1]
    shade = np.linspace(246, 150, edges.size - 1).round().astype(int)
    return edges, [hex_color((g, g, g)) for g in shade]


def operating_points_svg(aligned: pd.DataFrame, op: OperatingPoints | None = None) -> str | None:
    """Rig and sim motor operating points (binned to 3 px cells, darker where more) over the
    analysis' efficiency map (shaded cells, contours); None if no points."""
    clouds = {src: point_cloud(aligned, src) for src in SOURCES}
    if not any(c.size for c in clouds.values()):
        return None
    emap = drawn_map(op)
    chart = Chart(*MAP_PX, "Motor operating points over the efficiency map", "motor speed (rpm)",
                  "motor torque (N·m)", margins_px=(62, 10, 36))
    eff = emap.efficiency
    if eff is not None and np.isfinite(eff).any():
        best = float(np.nanmax(eff))
        edges, greys = _grey_levels(best)
        chart.cells(emap.speed_edges_rpm, emap.torque_edges_nm, eff, edges, greys,
                    f"motor efficiency ({emap.source})")
        sc = (emap.speed_edges_rpm[:-1] + emap.speed_edges_rpm[1:]) / 2
        tc = (emap.torque_edges_nm[:-1] + emap.torque_edges_nm[1:]) / 2
        chart.contours(sc, tc, eff, [lv for lv in CONTOUR_LEVELS if lv < best])
    for src, pts in clouds.items():
        if pts.size:
            chart.density(pts[:, 0], pts[:, 1], color(src), LABELS[src])
    chart.hline(0.0)
    return chart.svg(pad=(0.02, 0.02))


def all_figures(
    aligned: pd.DataFrame, shifts: pd.DataFrame | None, op: OperatingPoints | None = None
) -> dict[str, str]:
    """{plot id: SVG} for every panel with data, then the operating points."""
    out = time_series_svgs(aligned, shifts)
    svg = operating_points_svg(aligned, op)
    if svg is not None:
        out["operating_points"] = svg
    return out


def report_figures(
    aligned: pd.DataFrame, shifts: pd.DataFrame | None, op: OperatingPoints | None,
    segments: list[dict], session_cycle: str | None = None,
) -> tuple[dict[str, str], dict[str, str]]:
    """The HTML report's figures: all_figures' plots and trend_svgs' trends."""
    return all_figures(aligned, shifts, op), trend_svgs(segments, session_cycle)


def trend_svgs(segments: list[dict], session_cycle: str | None = None) -> dict[str, str]:
    """{trend id: SVG} of each repetition trend with data (sessions of two or more): a line
    per source and cycle over its complete repetitions, crosses alone for the incomplete
    ones (a short last repetition is not drawn as a jump of the line), as in report.rrd."""
    out: dict[str, str] = {}
    if len(segments) < 2:
        return out
    for trend in TRENDS:
        series = trend_series(segments, trend, session_cycle)
        if not series:
            continue
        chart = Chart(*TREND_PX, trend.title, "repetition")
        cycles = list(dict.fromkeys(s.cycle for s in series))
        for line in series:
            label = LABELS[line.source] + (f" {line.cycle}" if len(cycles) > 1 else "")
            if line.complete:
                style = _CYCLE_STYLES[cycles.index(line.cycle) % len(_CYCLE_STYLES)]
                chart.line(line.repetitions, line.values, color(line.source), label,
                           width_px=1.5, dash=style, marker="o")
            else:
                chart.markers(line.repetitions, line.values, color(line.source),
                              f"{label} (incomplete repetition)", shape="x", r_px=4.0)
        if not chart.empty:
            out[trend.path] = chart.svg(x_integer=True)
    return out
