"""SVG path data of chart marks, built with numpy in pixel coordinates: polylines reduced to
the pixel columns drawn (M4) and broken at NaN, post-steps, marker glyphs, error bars, cell
rectangles and point clouds binned to a pixel grid. No per-sample Python loop: each path is
one printf over all of its points."""

import numpy as np

# Marker glyphs as path data relative to the marker's centre, for a radius r (px).
_GLYPHS = {
    "^": "m0,{m}l{a},{b}h{c}z",  # up triangle, centroid at the centre
    "v": "m0,{r}l{a},-{b}h{c}z",
    "o": "m-{r},0a{r},{r} 0 1,0 {d},0a{r},{r} 0 1,0 -{d},0z",
    "D": "m0,{m}l{r},{r}l-{r},{r}l-{r},-{r}z",
    "x": "m-{r},-{r}l{d},{d}m0,-{d}l-{d},{d}",
}
FILLABLE = frozenset("^voD")  # the glyphs with an inside ("x" is strokes only)


def _num(value: float) -> str:
    return f"{value:.2f}".rstrip("0").rstrip(".")


def glyph(shape: str, r_px: float) -> str:
    """The relative path data of one marker of `shape` (^ v o D x) and radius `r_px`."""
    return _GLYPHS[shape].format(r=_num(r_px), m=_num(-r_px), a=_num(0.866 * r_px),
                                 b=_num(1.5 * r_px), c=_num(-1.732 * r_px), d=_num(2 * r_px))


def printf(pattern: str, *columns: np.ndarray) -> str:
    """`pattern` (with one %.1f per column) once per row of `columns`, concatenated."""
    if not columns or columns[0].size == 0:
        return ""
    values = np.column_stack(columns).ravel().tolist()
    return (pattern * columns[0].size) % tuple(values)


def m4_keep(x_px: np.ndarray, y_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(indices kept, run start flags) of a polyline with ascending x: per run of finite
    points and pixel column, its first, minimum, maximum and last point (M4), so a spike of
    one sample still reaches its peak; interior points of flat stretches are dropped."""
    idx = np.flatnonzero(np.isfinite(x_px) & np.isfinite(y_px))
    if idx.size == 0:
        return idx, np.zeros(0, dtype=bool)
    run_start = np.r_[True, np.diff(idx) > 1]
    x, y = x_px[idx], y_px[idx]
    run_end = np.r_[run_start[1:], True]
    flat = ~run_start & ~run_end
    flat[1:-1] &= (y[1:-1] == y[:-2]) & (y[1:-1] == y[2:])
    keep = ~flat
    idx, x, y, run_start = idx[keep], x[keep], y[keep], run_start[keep]
    col = np.floor(x)
    starts = np.flatnonzero(run_start | np.r_[True, col[1:] != col[:-1]])
    counts = np.diff(np.r_[starts, idx.size])
    group = np.repeat(np.arange(starts.size), counts)
    picked = [starts, starts + counts - 1]
    for extreme in (np.minimum, np.maximum):
        at = np.flatnonzero(y == np.repeat(extreme.reduceat(y, starts), counts))
        picked.append(at[np.r_[True, group[at][1:] != group[at][:-1]]])
    kept = np.zeros(idx.size, dtype=bool)
    kept[np.concatenate(picked)] = True
    return idx[kept], run_start[kept]


def polyline_d(x_px: np.ndarray, y_px: np.ndarray) -> str:
    """Path data of a polyline (x ascending) reduced by `m4_keep`: a new subpath after each
    NaN gap; points are the samples' own, rounded to 0.1 px."""
    keep, start = m4_keep(x_px, y_px)
    if keep.size == 0:
        return ""
    pattern = "".join(np.where(start, "M%.1f,%.1f", " %.1f,%.1f").tolist())
    return pattern % tuple(np.column_stack([x_px[keep], y_px[keep]]).ravel().tolist())


def step_post(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices of the staircase through (x, y) holding each value until the next x
    (matplotlib's where="post"): a NaN value leaves a gap until the next sample."""
    if x.size < 2:
        return x, y
    return np.repeat(x, 2)[1:], np.repeat(y, 2)[:-1]


def markers_d(x_px: np.ndarray, y_px: np.ndarray, shape: str, r_px: float) -> str:
    """Path data of one `shape` marker centred on each finite (x, y)."""
    ok = np.isfinite(x_px) & np.isfinite(y_px)
    return printf("M%.1f,%.1f" + glyph(shape, r_px), x_px[ok], y_px[ok])


def error_bars_d(x_px: np.ndarray, low_px: np.ndarray, high_px: np.ndarray, cap_px: float) -> str:
    """Path data of a vertical bar from low to high with caps at x, where all are finite."""
    ok = np.isfinite(x_px) & np.isfinite(low_px) & np.isfinite(high_px)
    x, lo, hi = x_px[ok], low_px[ok], high_px[ok]
    cap = _num(2 * cap_px)
    return printf(f"M%.1f,%.1fV%.1fM%.1f,%.1fh{cap}M%.1f,%.1fh{cap}",
                  x, lo, hi, x - cap_px, lo, x - cap_px, hi)


def rects_d(x0: np.ndarray, y0: np.ndarray, x1: np.ndarray, y1: np.ndarray) -> str:
    """Path data of one closed rectangle per row of corners (px)."""
    return printf("M%.1f,%.1fH%.1fV%.1fH%.1fz", x0, y0, x1, y1, x0)


def binned(x_px: np.ndarray, y_px: np.ndarray, cell_px: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(left, top, count) of each occupied `cell_px` square of the pixel grid (finite points
    only), in grid order: a dense cloud drawn as cells weighted by count, not as circles."""
    ok = np.isfinite(x_px) & np.isfinite(y_px)
    ix = np.floor(x_px[ok] / cell_px).astype(np.int64)
    iy = np.floor(y_px[ok] / cell_px).astype(np.int64)
    if ix.size == 0:
        return np.empty(0), np.empty(0), np.empty(0, dtype=np.int64)
    span = int(iy.max() - iy.min()) + 1
    keys, counts = np.unique((ix - ix.min()) * span + (iy - iy.min()), return_counts=True)
    left = (keys // span + ix.min()) * cell_px
    top = (keys % span + iy.min()) * cell_px
    return left.astype(np.float64), top.astype(np.float64), counts


def contour_lines(x, y, values, levels) -> list[tuple[float, list[np.ndarray]]]:
    """[(level, [(n, 2) data-coordinate lines])] of `values` (shape (len(x), len(y)) over
    the cell centres x, y; NaN masked) at each level that has a line (contourpy, as
    matplotlib's own contour)."""
    from contourpy import contour_generator

    grid = np.ma.masked_invalid(np.asarray(values, dtype=np.float64).T)
    gen = contour_generator(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64),
                            grid, name="serial")
    found = [(float(level), [ln for ln in gen.lines(level) if len(ln) > 1]) for level in levels]
    return [(level, lines) for level, lines in found if lines]
