"""report.rrd: the aligned traces, shifts, operating points and metrics, laid out for Rerun.

Everything is logged column-wise (`send_columns`) on one timeline, `time`, in seconds from
the test start; the blueprint opens it as rig-vs-simulation plots, the operating points over
the efficiency map and a text panel with the metrics and grades.
"""

import uuid
from pathlib import Path

import numpy as np
import pandas as pd
import rerun as rr
import rerun.blueprint as rrb

from rigval.analysis.operating_points import EfficiencyMap, drawn_map, point_cloud

from .panels import (
    COLORS,
    LABELS,
    PANELS,
    SOURCES,
    TRENDS,
    Trend,
    TrendSeries,
    segment_cycle,
    shift_events,
    traces,
    trend_series,
)

APPLICATION_ID = "rigval_report"
TIMELINE = "time"
REPETITION_TIMELINE = "repetition"  # the trends' own axis; on `time` they sit at each end
INCOMPLETE_MARKER = "cross"
CYCLE_MARKERS = ("circle", "square", "diamond", "up", "down", "asterisk")
METRICS_ENTITY = "metrics"
MAP_ENTITY = "operating_points"
_MISSING_RGB = (40, 40, 40)


def write_rrd(
    path: str | Path,
    aligned: pd.DataFrame,
    shifts: pd.DataFrame | None,
    op: object,
    metrics_markdown: str,
    segments: list[dict] | None = None,
    session_cycle: str | None = None,
) -> Path:
    """Write report.rrd at `path` (recording + blueprint) and return the path;
    `metrics_markdown` is render_markdown's text, whose values are already escaped;
    `segments` (report.json's) add the per-repetition trends for sessions of two or more,
    by cycle (a segment's `cycle`, else `session_cycle`). The blueprint, the metrics and the
    trends come first, so a viewer streaming the file shows them before the long traces."""
    path = Path(path)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=str(uuid.uuid4()), send_properties=False)
    rec.save(path)
    t_s = aligned["time_s"].to_numpy(dtype=np.float64)
    emap = drawn_map(op)
    # every view shows the whole session, the trends' points at each repetition's end too
    ends = [float(seg["end_s"]) for seg in segments or []]
    span = (float(t_s[0]) if t_s.size else 0.0, max([*t_s[-1:].tolist(), *ends], default=0.0))
    rec.send_blueprint(blueprint(emap, span, _send_trends(rec, segments or [], session_cycle)))
    rec.log(
        METRICS_ENTITY,
        rr.TextDocument(metrics_markdown, media_type=rr.MediaType.MARKDOWN),
        static=True,
    )
    for panel in PANELS:
        for key, values in traces(aligned, panel).items():
            send_series(rec, f"{panel.path}/{key}", t_s, values, LABELS[key], COLORS[key])
    _send_shifts(rec, aligned, shifts)
    _send_operating_points(rec, aligned, emap)
    rec.flush()
    rec.disconnect()
    return path


def send_series(
    rec: rr.RecordingStream,
    entity: str,
    times: np.ndarray,
    values: np.ndarray,
    name: str,
    color: tuple[int, int, int],
    timeline: str = TIMELINE,
) -> None:
    """One named line of finite values, column-wise: on the `time` timeline in seconds, or
    on another timeline as sequence numbers."""
    ok = np.isfinite(values)
    rec.log(entity, rr.SeriesLines(names=name, colors=color), static=True)
    index = (
        rr.TimeColumn(timeline, duration=times[ok])
        if timeline == TIMELINE
        else rr.TimeColumn(timeline, sequence=np.asarray(times)[ok].astype(np.int64))
    )
    rec.send_columns(entity, indexes=[index], columns=rr.Scalars.columns(scalars=values[ok]))


def _send_shifts(
    rec: rr.RecordingStream, aligned: pd.DataFrame, shifts: pd.DataFrame | None
) -> None:
    """Shift events as markers on the gear plot at the gear after the shift, ▲ up / ▼ down."""
    for src in SOURCES:
        events = shift_events(shifts, src, aligned)
        for kind, marker in (("up", "Up"), ("down", "Down")):
            sel = events[(events["kind"] == kind) & np.isfinite(events["gear"])]
            if sel.empty:
                continue
            entity = f"gear/shifts/{src}_{kind}"
            points = rr.SeriesPoints(
                names=f"{LABELS[src]} {kind}-shift",
                colors=COLORS[src],
                markers=marker,
                marker_sizes=6.0,
            )
            rec.log(entity, points, static=True)
            rec.send_columns(
                entity,
                indexes=[rr.TimeColumn(TIMELINE, duration=sel["time_s"].to_numpy())],
                columns=rr.Scalars.columns(scalars=sel["gear"].to_numpy(dtype=np.float64)),
            )


def trend_entity(trend: Trend, series: TrendSeries) -> str:
    """The entity path of one trend series: `<trend>/<cycle>/<source>[_incomplete]`."""
    leaf = series.source if series.complete else f"{series.source}_incomplete"
    return f"{trend.path}/{rr.escape_entity_path_part(series.cycle)}/{leaf}"


def _trend_style(series: TrendSeries, n_cycles: int, cycles: list[str]) -> list:
    """Complete repetitions: a line with a marker per value (so one value still shows);
    incomplete ones: crosses alone, named as such. Cycles differ by marker and name."""
    name = LABELS[series.source] + (f" {series.cycle}" if n_cycles > 1 else "")
    color = COLORS[series.source]
    if not series.complete:
        return [rr.SeriesPoints(names=f"{name} (incomplete repetition)", colors=color,
                                markers=INCOMPLETE_MARKER, marker_sizes=6.0)]
    marker = CYCLE_MARKERS[cycles.index(series.cycle) % len(CYCLE_MARKERS)]
    return [rr.SeriesLines(names=name, colors=color),
            rr.SeriesPoints(names=name, colors=color, markers=marker, marker_sizes=3.0)]


def _send_trends(
    rec: rr.RecordingStream, segments: list[dict], session_cycle: str | None
) -> list[str]:
    """Each repetition trend at the repetition's end on `time` (the timeline the blueprint
    shows) and on `repetition`, grouped by cycle and completeness; returns the trend paths
    logged (none for a one-repetition session)."""
    if len(segments) < 2:
        return []
    end_s = {seg["repetition"]: float(seg["end_s"]) for seg in segments}
    cycles = list(dict.fromkeys(segment_cycle(seg, session_cycle) for seg in segments))
    logged = []
    for trend in TRENDS:
        found = trend_series(segments, trend, session_cycle)
        for series in found:
            entity = trend_entity(trend, series)
            rec.log(entity, *_trend_style(series, len(cycles), cycles), static=True)
            rec.send_columns(
                entity,
                indexes=[
                    rr.TimeColumn(REPETITION_TIMELINE, sequence=series.repetitions),
                    rr.TimeColumn(
                        TIMELINE, duration=np.array([end_s[int(k)] for k in series.repetitions])),
                ],
                columns=rr.Scalars.columns(scalars=series.values),
            )
        if found:
            logged.append(trend.path)
    return logged


def _pixels(emap: EfficiencyMap, xy: np.ndarray) -> np.ndarray:
    """(rpm, N*m) -> image pixel coordinates (x right = speed, y down = decreasing torque)."""
    ns, nt = emap.speed_edges_rpm.size - 1, emap.torque_edges_nm.size - 1
    px = np.interp(xy[:, 0], emap.speed_edges_rpm, np.arange(ns + 1))
    py = nt - np.interp(xy[:, 1], emap.torque_edges_nm, np.arange(nt + 1))
    return np.column_stack([px, py])


# matplotlib's viridis at 17 evenly spaced points (linear between them: within 6 of 255 of
# the full colormap), so report.rrd needs no plotting library.
_VIRIDIS = np.frombuffer(bytes.fromhex(
    "440154 48186a 472d7b 424086 3b528b 33638d 2c728e 26828e 21918c 1fa088 28ae80 3fbc73 "
    "5ec962 84d44b addc30 d8e219 fde725"), dtype=np.uint8).reshape(-1, 3).astype(np.float64)


def map_rgb(emap: EfficiencyMap) -> np.ndarray:
    """The efficiency map as an (n_torque, n_speed, 3) uint8 image, high torque on top."""
    ns, nt = emap.speed_edges_rpm.size - 1, emap.torque_edges_nm.size - 1
    if emap.efficiency is None:
        return np.full((nt, ns, 3), _MISSING_RGB, dtype=np.uint8)
    grid = emap.efficiency.T[::-1]
    finite = grid[np.isfinite(grid)]
    lo, hi = (np.percentile(finite, 5), np.max(finite)) if finite.size else (0.0, 1.0)
    norm = np.clip((grid - lo) / max(hi - lo, 1e-9), 0, 1)
    at = np.linspace(0.0, 1.0, len(_VIRIDIS))
    rgb = np.stack([np.interp(np.nan_to_num(norm), at, _VIRIDIS[:, k]) for k in range(3)],
                   axis=-1).astype(np.uint8)
    rgb[~np.isfinite(grid)] = _MISSING_RGB
    return rgb


def _send_operating_points(
    rec: rr.RecordingStream, aligned: pd.DataFrame, emap: EfficiencyMap
) -> None:
    """The map as an image, each source's points as a static cloud and as a moving cursor."""
    ns, nt = emap.speed_edges_rpm.size - 1, emap.torque_edges_nm.size - 1
    rec.log(f"{MAP_ENTITY}/efficiency_map", rr.Image(map_rgb(emap)), static=True)
    corners = np.array(
        [
            [emap.speed_edges_rpm[0], emap.torque_edges_nm[0]],
            [emap.speed_edges_rpm[-1], emap.torque_edges_nm[-1]],
            [emap.speed_edges_rpm[-1], 0.0],
        ]
    )
    labels = [f"{c[0]:.0f} rpm, {c[1]:+.0f} N·m" for c in corners]
    rec.log(
        f"{MAP_ENTITY}/axes",
        rr.Points2D(
            _pixels(emap, corners),
            labels=labels,
            radii=0.2,
            colors=(255, 255, 255),
            show_labels=True,
        ),
        static=True,
    )
    zero = _pixels(
        emap, np.array([[emap.speed_edges_rpm[0], 0.0], [emap.speed_edges_rpm[-1], 0.0]])
    )
    rec.log(
        f"{MAP_ENTITY}/zero_torque",
        rr.LineStrips2D([zero], colors=(255, 255, 255), radii=0.05),
        static=True,
    )
    t_s = aligned["time_s"].to_numpy(dtype=np.float64)
    radius = 0.004 * max(ns, nt)
    for src in SOURCES:
        cloud = point_cloud(aligned, src)
        if cloud.size == 0:
            continue
        rec.log(
            f"{MAP_ENTITY}/{src}/cloud",
            rr.Points2D(_pixels(emap, cloud), radii=radius, colors=(*COLORS[src], 110)),
            static=True,
        )
        xy = aligned[[f"{src}.motor_speed_rpm", f"{src}.motor_torque_nm"]].to_numpy(
            dtype=np.float64
        )
        ok = np.isfinite(xy).all(axis=1)
        rec.send_columns(
            f"{MAP_ENTITY}/{src}/now",
            indexes=[rr.TimeColumn(TIMELINE, duration=t_s[ok])],
            columns=rr.Points2D.columns(positions=_pixels(emap, xy[ok])),
        )
        rec.log(
            f"{MAP_ENTITY}/{src}/now",
            rr.Points2D.from_fields(
                radii=4 * radius, colors=COLORS[src], labels=LABELS[src], show_labels=True
            ),
            static=True,
        )


def _whole_session(span: tuple[float, float]) -> dict:
    """A time-series view's query and x-axis range over the whole recording (the viewer
    would otherwise open on the last seconds)."""
    start = rrb.TimeRangeBoundary.absolute(seconds=span[0])
    end = rrb.TimeRangeBoundary.absolute(seconds=span[1])
    return {
        "time_ranges": rrb.VisibleTimeRange(TIMELINE, start=start, end=end),
        "axis_x": rrb.TimeAxis(view_range=rr.TimeRange(start=start, end=end)),
    }


def blueprint(
    emap: EfficiencyMap, span: tuple[float, float] = (0.0, 0.0), trends: list[str] | None = None
) -> rrb.Blueprint:
    """Left: speed, motor and gear plots; middle: DC and SOC; right: the map and the metrics;
    with repetition trends, a fourth column of them. Every plot shows `span` (s) in full."""
    views = {
        p.path: rrb.TimeSeriesView(origin=f"/{p.path}", name=p.title, **_whole_session(span))
        for p in PANELS
    }
    map_name = f"Operating points over the efficiency map ({emap.source})"
    columns = [
        rrb.Vertical(views["speed"], views["motor/speed"], views["motor/torque"], views["gear"]),
        rrb.Vertical(views["dc/voltage"], views["dc/current"], views["dc/power"], views["soc"]),
        rrb.Vertical(
            rrb.Spatial2DView(origin=f"/{MAP_ENTITY}", name=map_name),
            rrb.TextDocumentView(origin=f"/{METRICS_ENTITY}", name="Metrics and grades"),
        ),
    ]
    shares = [2, 2, 1.6]
    if trends:
        titles = {t.path: t.title for t in TRENDS}
        columns.append(
            rrb.Vertical(
                *[
                    rrb.TimeSeriesView(origin=f"/{p}", name=titles[p], **_whole_session(span))
                    for p in trends
                ]
            )
        )
        shares.append(1.4)
    # the time panel is pinned to `time`: every view, the trends too, plots against it (a
    # viewer left to pick could open on `repetition`, where the signal plots are empty)
    return rrb.Blueprint(
        rrb.Horizontal(*columns, column_shares=shares),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        collapse_panels=True,
    )
