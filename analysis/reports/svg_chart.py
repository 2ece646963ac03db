"""Charts drawn as SVG text for the HTML reports, with no plotting library: axes with nice
ticks, light grid, left-aligned title, legend and colour scale, over lines (M4-decimated,
broken at NaN, or post-steps), markers, error bars, shaded cells with contour lines and
binned point clouds. Every text is escaped (`escape.html_text`); same input, same bytes."""

import numpy as np

from . import svg_marks as sm
from .svg_render import ColorBar, Mark, render

# A style per line kind ('-' solid, '--' dashed, ':' dotted, '-.' dash-dot), as matplotlib's.
DASHES = {"-": "", "--": "6 3", ":": "1.5 2.5", "-.": "6 2.5 1.5 2.5"}
# matplotlib's default colour cycle (tab10), for charts with a line per group.
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")


def hex_color(rgb: tuple[int, int, int]) -> str:
    """An (r, g, b) 0..255 colour as #rrggbb."""
    return "#" + "".join(f"{int(c):02x}" for c in rgb)


def _finite(*arrays) -> bool:
    return any(np.isfinite(np.asarray(a, dtype=np.float64)).any() for a in arrays)


class Chart:
    """One figure of `width_px` x `height_px`: add marks, then `svg()` draws them."""

    def __init__(self, width_px: int, height_px: int, title: str, x_label: str = "",
                 y_label: str = "", margins_px: tuple[int, int, int] = (58, 12, 34)):
        self.width, self.height = width_px, height_px
        self.title, self.x_label, self.y_label = title, x_label, y_label
        self.left, self.right, self.bottom = margins_px
        self.marks: list[Mark] = []
        self.color_bar: ColorBar | None = None

    @property
    def empty(self) -> bool:
        """True when no mark with data was added."""
        return not self.marks

    def line(self, x, y, color: str, label: str | None = None, *, width_px: float = 1.0,
             dash: str = "-", step: bool = False, marker: str | None = None) -> None:
        """A line through (x, y), x ascending; `step`: held until the next x (where='post');
        `marker`: a glyph at each point too. Skipped when y has no finite value."""
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        if _finite(y):
            self.marks.append(Mark("line", x, y, color, label, {
                "width": width_px, "dash": DASHES[dash], "step": step, "marker": marker}))

    def markers(self, x, y, color: str, label: str | None = None, *, shape: str = "o",
                filled: bool = True, r_px: float = 3.0) -> None:
        """A marker of `shape` (^ v o D x) at each finite (x, y), filled or hollow."""
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        if _finite(y):
            self.marks.append(Mark("markers", x, y, color, label, {
                "shape": shape, "filled": filled and shape in sm.FILLABLE, "r": r_px}))

    def error_bars(self, x, y, low, high, color: str, label: str | None = None) -> None:
        """Filled circles at (x, y) with vertical bars from `low` to `high` (an interval)."""
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
        if _finite(y):
            self.marks.append(Mark("errorbars", x, y, color, label, {"low": low, "high": high}))

    def hline(self, y: float, color: str = "#000", width_px: float = 0.6) -> None:
        """A horizontal line across the plot at `y` (its value joins the y range)."""
        self.marks.append(Mark("hline", np.empty(0), np.array([float(y)]), color, None,
                               {"width": width_px}))

    def vlines(self, x, color: str, label: str | None = None, width_px: float = 0.8) -> None:
        """A vertical line across the plot at each x (the values join the x range)."""
        x = np.asarray(x, dtype=np.float64)
        if _finite(x):
            self.marks.append(Mark("vlines", x, np.empty(0), color, label, {"width": width_px}))

    def density(self, x, y, color: str, label: str | None = None, cell_px: float = 3.0) -> None:
        """A dense point cloud binned to `cell_px` squares, each drawn once with an opacity
        growing with its point count (log scale)."""
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        if _finite(x) and _finite(y):
            self.marks.append(Mark("density", x, y, color, label, {"cell": cell_px}))

    def cells(self, x_edges, y_edges, values, edges, colors: list[str], label: str) -> None:
        """Grid cells (values of shape (x cells, y cells), NaN left blank) shaded by level
        (`edges` bound each of `colors`), with their colour scale beside the plot."""
        values = np.asarray(values, dtype=np.float64)
        if _finite(values):
            self.marks.append(Mark("cells", np.asarray(x_edges, dtype=np.float64),
                                   np.asarray(y_edges, dtype=np.float64), "", None,
                                   {"values": values, "edges": np.asarray(edges),
                                    "colors": colors}))
            self.color_bar = ColorBar(np.asarray(edges, dtype=np.float64), colors, label)

    def contours(self, x, y, values, levels, color: str = "#404040") -> None:
        """Contour lines of `values` (shape (x, y), NaN masked) at `levels`, labelled."""
        lines = sm.contour_lines(x, y, values, levels)
        if lines:
            self.marks.append(Mark("contours", np.empty(0), np.empty(0), color, None,
                                   {"lines": lines}))

    def svg(self, *, x_range: tuple[float, float] | None = None,
            pad: tuple[float, float] = (0.05, 0.05), x_integer: bool = False,
            y_integer: bool = False, x_ticks: tuple[list[float], list[str]] | None = None,
            x_tick_angle: float = 0.0) -> str:
        """The chart as one <svg> element (px size, viewBox, scales down to its container):
        the x range given or the data's widened by `pad` (fractions of the span, x and y),
        whole-number ticks if asked, or the given (positions, labels) slanted by the angle."""
        return render(self, x_range, pad, x_integer, y_integer, x_ticks, x_tick_angle)

