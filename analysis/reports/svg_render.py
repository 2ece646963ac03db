"""A `svg_chart.Chart` drawn as SVG text: the header row (title, legend), grid, marks, frame,
ticks, axis labels and colour scale. Each mark is a <path> (or a group of them) whose class
says what it is and whose `data-label` carries its legend label, so tests and readers can
find it."""

from dataclasses import dataclass, field

import numpy as np

from . import svg_marks as sm
from .escape import html_text
from .svg_axes import Axis, data_range, make_axis

FONT = "system-ui,-apple-system,'Segoe UI',sans-serif"
TITLE_PX, TEXT_PX, LEGEND_PX = 12, 10.5, 10


def text_width_px(text: str, size_px: float) -> float:
    """The width of `text` in a sans-serif font of `size_px`, estimated (no font metrics)."""
    return 0.56 * size_px * len(text)


@dataclass
class Mark:
    """One drawn series: data x and y (for the axes' ranges), colour, legend label, style."""

    kind: str
    x: np.ndarray
    y: np.ndarray
    color: str
    label: str | None
    style: dict = field(default_factory=dict)


@dataclass
class ColorBar:
    """A stepped colour scale beside the plot: level edges, one colour per level, a label."""

    edges: np.ndarray
    colors: list[str]
    label: str


def text(x: float, y: float, value: str, size_px: float, anchor: str = "start",
         extra: str = "") -> str:
    """An escaped <text> element at (x, y)."""
    return (f'<text x="{x:.1f}" y="{y:.1f}" font-size="{size_px}" text-anchor="{anchor}"{extra}>'
            f"{html_text(value)}</text>")


_ROW_PX = 15  # one legend row below the title
_GRID = 'stroke="#000" stroke-opacity=".12" stroke-width=".8"'


def render(chart, x_range, pad, x_integer: bool, y_integer: bool, x_ticks,
           x_tick_angle: float) -> str:
    """The <svg> element of `chart` (see Chart.svg)."""
    legend, rows = _legend_layout(chart)
    top = 26 + _ROW_PX * rows + 6
    xa, ya = _axes(chart, top, x_range, pad, x_integer, y_integer, x_ticks)
    w, h = chart.width, chart.height
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" '
        f'viewBox="0 0 {w} {h}" role="img" style="max-width:100%;height:auto" '
        f'font-family="{FONT}" fill="#222"><title>{html_text(chart.title)}</title>',
        f'<rect class="background" width="{w}" height="{h}" fill="#fff"/>',
        text(chart.left, 17, chart.title, TITLE_PX, extra=' class="title"'),
        _grid(xa, ya),
        *(_DRAW[m.kind](m, xa, ya) for m in chart.marks),
        f'<rect class="frame" x="{xa.px0:.1f}" y="{ya.px1:.1f}" width="{xa.px1 - xa.px0:.1f}" '
        f'height="{ya.px0 - ya.px1:.1f}" fill="none" stroke="#444" stroke-width=".8"/>',
        _x_ticks(xa, ya, x_tick_angle), _y_ticks(xa, ya), _axis_labels(chart, xa, ya),
        legend,
    ]
    if chart.color_bar is not None:
        parts.append(_color_bar(chart, xa, ya))
    parts.append("</svg>")
    return "".join(parts)


def _axes(chart, top_px: float, x_range, pad, x_integer: bool, y_integer: bool, x_ticks
          ) -> tuple[Axis, Axis]:
    """The x and y axes over the marks' data, the plot spanning top_px to the bottom margin."""
    xs, ys = _extent(chart.marks)
    if x_range is None:
        x_range = data_range(*xs, pad[0])
    y_range = data_range(*ys, pad[1])
    right = chart.width - chart.right - (70 if chart.color_bar else 0)
    x_axis = make_axis(*x_range, chart.left, right, integer=x_integer, ticks=x_ticks)
    y_axis = make_axis(*y_range, chart.height - chart.bottom, top_px, integer=y_integer)
    return x_axis, y_axis


def _extent(marks: list[Mark]) -> tuple[tuple[float, float], tuple[float, float]]:
    """The finite data range of the marks along x and y ((0, 1) for an axis without data)."""
    xs, ys = [], []
    for m in marks:
        ok = np.isfinite(m.x) & np.isfinite(m.y) if m.x.size == m.y.size else slice(None)
        xs.append(m.x[ok])
        ys.append(m.y[ok])
        if m.kind == "errorbars":
            ys += [m.style["low"], m.style["high"]]
    x, y = np.concatenate(xs), np.concatenate(ys)
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    return ((x.min(), x.max()) if x.size else (0.0, 1.0),
            (y.min(), y.max()) if y.size else (0.0, 1.0))


def _grid(xa: Axis, ya: Axis) -> str:
    xs = np.array(xa.ticks)
    ys = np.array(ya.ticks)
    d = (sm.printf("M%.1f,%.1fV%.1f", xa.px(xs), np.full(xs.size, ya.px0), np.full(xs.size, ya.px1))
         + sm.printf("M%.1f,%.1fH%.1f", np.full(ys.size, xa.px0), ya.px(ys),
                     np.full(ys.size, xa.px1)))
    return f'<path class="grid" fill="none" {_GRID} d="{d}"/>'


def _x_ticks(xa: Axis, ya: Axis, angle: float) -> str:
    px = xa.px(np.array(xa.ticks))
    marks = sm.printf("M%.1f,%.1fv4", px, np.full(px.size, ya.px0))
    labels = []
    for x, label in zip(px.tolist(), xa.labels, strict=True):
        if angle:
            rot = f' transform="rotate({-angle:g} {x:.1f} {ya.px0 + 14:.1f})"'
            labels.append(text(x, ya.px0 + 14, label, TEXT_PX, "end", rot))
        else:
            labels.append(text(x, ya.px0 + 15, label, TEXT_PX, "middle"))
    return (f'<g class="x-ticks"><path fill="none" stroke="#444" stroke-width=".8" d="{marks}"/>'
            + "".join(labels) + "</g>")


def _y_ticks(xa: Axis, ya: Axis) -> str:
    py = ya.px(np.array(ya.ticks))
    marks = sm.printf("M%.1f,%.1fh-4", np.full(py.size, xa.px0), py)
    labels = "".join(text(xa.px0 - 6, y + 3.5, label, TEXT_PX, "end")
                     for y, label in zip(py.tolist(), ya.labels, strict=True))
    return (f'<g class="y-ticks"><path fill="none" stroke="#444" stroke-width=".8" d="{marks}"/>'
            f"{labels}</g>")


def _axis_labels(chart, xa: Axis, ya: Axis) -> str:
    out = ""
    if chart.x_label:
        out += text((xa.px0 + xa.px1) / 2, chart.height - 5, chart.x_label, TEXT_PX, "middle",
                    ' class="x-label"')
    if chart.y_label:
        mid = (ya.px0 + ya.px1) / 2
        out += text(13, mid, chart.y_label, TEXT_PX, "middle",
                    f' class="y-label" transform="rotate(-90 13 {mid:.1f})"')
    return out


def _stroke(m: Mark, width: float) -> str:
    dash = m.style.get("dash")
    return (f'fill="none" stroke="{m.color}" stroke-width="{width:g}" stroke-linejoin="round"'
            + (f' stroke-dasharray="{dash}"' if dash else ""))


def _label(m: Mark) -> str:
    return f' data-label="{html_text(m.label)}"' if m.label is not None else ""


def _line(m: Mark, xa: Axis, ya: Axis) -> str:
    x, y = (sm.step_post(m.x, m.y) if m.style["step"] else (m.x, m.y))
    out = (f'<path class="{"step" if m.style["step"] else "line"}"{_label(m)} '
           f'{_stroke(m, m.style["width"])} d="{sm.polyline_d(xa.px(x), ya.px(y))}"/>')
    if m.style["marker"]:
        out += _markers(Mark("markers", m.x, m.y, m.color, m.label,
                             {"shape": m.style["marker"], "filled": True, "r": 3.0}), xa, ya)
    return out


def _markers(m: Mark, xa: Axis, ya: Axis) -> str:
    filled = m.style["filled"]
    fill = f'fill="{m.color}"' if filled else 'fill="none"'
    return (f'<path class="markers {"filled" if filled else "hollow"}"{_label(m)} '
            f'data-shape="{m.style["shape"]}" {fill} stroke="{m.color}" stroke-width="1.1" '
            f'd="{sm.markers_d(xa.px(m.x), ya.px(m.y), m.style["shape"], m.style["r"])}"/>')


def _error_bars(m: Mark, xa: Axis, ya: Axis) -> str:
    bars = sm.error_bars_d(xa.px(m.x), ya.px(m.style["low"]), ya.px(m.style["high"]), 4.0)
    dots = Mark("markers", m.x, m.y, m.color, m.label, {"shape": "o", "filled": True, "r": 3.0})
    return (f'<path class="errorbars"{_label(m)} fill="none" stroke="{m.color}" '
            f'stroke-width="1.2" d="{bars}"/>' + _markers(dots, xa, ya))


def _hline(m: Mark, xa: Axis, ya: Axis) -> str:
    y = float(ya.px(m.y[0]))
    return (f'<path class="hline" stroke="{m.color}" stroke-width="{m.style["width"]:g}" '
            f'd="M{xa.px0:.1f},{y:.1f}H{xa.px1:.1f}"/>')


def _vlines(m: Mark, xa: Axis, ya: Axis) -> str:
    x = xa.px(m.x[np.isfinite(m.x)])
    d = sm.printf("M%.1f,%.1fV%.1f", x, np.full(x.size, ya.px0), np.full(x.size, ya.px1))
    return (f'<path class="vlines"{_label(m)} stroke="{m.color}" '
            f'stroke-width="{m.style["width"]:g}" d="{d}"/>')


def _density(m: Mark, xa: Axis, ya: Axis) -> str:
    """One path per opacity step: 0.2 for a single point up to 0.8 at the densest cell."""
    cell = m.style["cell"]
    left, top, count = sm.binned(xa.px(m.x), ya.px(m.y), cell)
    weight = np.log(count) / np.log(max(count.max(), 2))
    step = np.minimum((weight * 4).round().astype(np.int64), 4)
    paths = [f'<path fill-opacity="{0.2 + 0.15 * k:.2f}" '
             f'd="{sm.rects_d(left[sel], top[sel], left[sel] + cell, top[sel] + cell)}"/>'
             for k in range(5) if (sel := step == k).any()]
    return (f'<g class="density"{_label(m)} fill="{m.color}" shape-rendering="crispEdges">'
            + "".join(paths) + "</g>")


def _cells(m: Mark, xa: Axis, ya: Axis) -> str:
    values, edges, colors = m.style["values"], m.style["edges"], m.style["colors"]
    level = np.clip(np.digitize(values, edges[1:-1]), 0, len(colors) - 1)
    x0, y0 = np.meshgrid(xa.px(m.x[:-1]), ya.px(m.y[1:]), indexing="ij")
    x1, y1 = np.meshgrid(xa.px(m.x[1:]), ya.px(m.y[:-1]), indexing="ij")
    ok = np.isfinite(values)
    paths = [f'<path fill="{color}" d="{sm.rects_d(x0[sel], y0[sel], x1[sel], y1[sel])}"/>'
             for k, color in enumerate(colors) if (sel := ok & (level == k)).any()]
    return '<g class="cells" shape-rendering="crispEdges">' + "".join(paths) + "</g>"


def _contours(m: Mark, xa: Axis, ya: Axis) -> str:
    """One path per level; its label on its longest line, at a point along it staggered by
    level (from 20 % to 80 % of its length), so the labels of neighbouring levels part."""
    out = [f'<g class="contours" fill="none" stroke="{m.color}" stroke-width=".7">']
    labels = []
    n = len(m.style["lines"])
    for k, (level, lines) in enumerate(m.style["lines"]):
        drawn = [np.column_stack([xa.px(ln[:, 0]), ya.px(ln[:, 1])]) for ln in lines]
        d = "".join("M" + sm.printf(" %.1f,%.1f", ln[:, 0], ln[:, 1])[1:] for ln in drawn)
        out.append(f'<path data-level="{level:g}" d="{d}"/>')
        arc = [np.r_[0.0, np.cumsum(np.hypot(*np.diff(ln, axis=0).T))] for ln in drawn]
        i = int(np.argmax([a[-1] for a in arc]))
        at = int(np.searchsorted(arc[i], arc[i][-1] * (0.2 + 0.6 * k / max(n - 1, 1))))
        x, y = drawn[i][min(at, len(drawn[i]) - 1)]
        labels.append(text(float(x), float(y) + 3, f"{level:.2f}", 8, "middle",
                           ' stroke="#fff" stroke-width="2.5" paint-order="stroke"'))
    return "".join(out) + '</g><g class="contour-labels" fill="#333">' + "".join(labels) + "</g>"


_DRAW = {"line": _line, "markers": _markers, "errorbars": _error_bars, "hline": _hline,
         "vlines": _vlines,
         "density": _density, "cells": _cells, "contours": _contours}


def _glyph(m: Mark, x: float, y: float) -> str:
    """The legend's sample of `m`, 20 px wide, left edge x, centred on y."""
    if m.kind == "line":
        out = f'<path {_stroke(m, max(m.style["width"], 1.2))} d="M{x:.1f},{y:.1f}h20"/>'
        if m.style["marker"]:
            glyph = sm.glyph(m.style["marker"], 3)
            out += f'<path fill="{m.color}" d="M{x + 10:.1f},{y:.1f}{glyph}"/>'
        return out
    if m.kind == "vlines":
        return f'<path stroke="{m.color}" stroke-width="1.2" d="M{x + 10:.1f},{y - 6:.1f}v12"/>'
    if m.kind == "density":
        return (f'<rect x="{x + 6:.1f}" y="{y - 4:.1f}" width="8" height="8" fill="{m.color}" '
                'fill-opacity=".6"/>')
    shape, filled = m.style.get("shape", "o"), m.style.get("filled", True)
    bar = f"M{x + 10:.1f},{y - 6:.1f}v12" if m.kind == "errorbars" else ""
    return (f'<path fill="{m.color if filled else "none"}" stroke="{m.color}" stroke-width="1.1" '
            f'd="{bar}M{x + 10:.1f},{y:.1f}{sm.glyph(shape, m.style.get("r", 3.0))}"/>')


def _legend_layout(chart) -> tuple[str, int]:
    """(the legend's SVG, rows it takes below the title): one row right-aligned beside the
    title if it fits, else as many right-aligned rows below it as needed."""
    entries = [(m, 30 + text_width_px(m.label, LEGEND_PX)) for m in chart.marks if m.label]
    if not entries:
        return "", 0
    right = chart.width - chart.right
    room = right - chart.left
    beside = sum(w for _, w in entries) + text_width_px(chart.title, TITLE_PX) + 20 <= room
    rows: list[list[tuple[Mark, float]]] = [[]]
    for entry in entries:
        if rows[-1] and sum(w for _, w in rows[-1]) + entry[1] > room and not beside:
            rows.append([])
        rows[-1].append(entry)
    out = ['<g class="legend">']
    for i, row in enumerate(rows):
        y = 13 + (0 if beside else _ROW_PX * (i + 1))
        x = right - sum(w for _, w in row)
        for m, width in row:
            out.append(_glyph(m, x, y) + text(x + 24, y + 3.5, m.label, LEGEND_PX))
            x += width
    return "".join(out) + "</g>", 0 if beside else len(rows)


def _color_bar(chart, xa: Axis, ya: Axis) -> str:
    """The stepped colour scale right of the plot: one equal band per level, edges labelled."""
    bar = chart.color_bar
    y = np.linspace(ya.px0, ya.px1, bar.edges.size)
    x0 = xa.px1 + 14
    rects = "".join(f'<rect x="{x0:.1f}" y="{b:.1f}" width="12" height="{a - b:.1f}" fill="{c}"/>'
                    for a, b, c in zip(y[:-1].tolist(), y[1:].tolist(), bar.colors, strict=True))
    labels = "".join(text(x0 + 16, py + 3, f"{e:.2f}", 8.5)
                     for py, e in zip(y.tolist(), bar.edges.tolist(), strict=True))
    mid = (ya.px0 + ya.px1) / 2
    title = text(x0 + 58, mid, bar.label, TEXT_PX, "middle",
                 f' transform="rotate(-90 {x0 + 58:.1f} {mid:.1f})"')
    return (f'<g class="color-bar"><rect x="{x0:.1f}" y="{ya.px1:.1f}" width="12" '
            f'height="{ya.px0 - ya.px1:.1f}" fill="none" stroke="#444" stroke-width=".6"/>'
            f"{rects}{labels}{title}</g>")
