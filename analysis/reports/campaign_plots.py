"""summary.html's figures as inline SVG (`svg_chart`): group means with 95 % intervals,
gains, and each figure over the sessions."""

import numpy as np
import pandas as pd

from rigval.analysis.campaign_stats import Campaign

from .campaign_tables import KPI_TITLES, group_label
from .plots import color
from .svg_chart import PALETTE, Chart

_SIDES = ("rig", "sim")
_OFFSET = 0.1  # rig left, sim right of each group's position, so the intervals do not overlap


def _width_px(n_groups: int) -> int:
    return int(max(500, 90 * n_groups + 200))


def _categories(labels: list[str]) -> dict:
    """The x axis of a chart over groups: one position per label, labels slanted."""
    return {"x_range": (-0.6, len(labels) - 0.4), "x_integer": True,
            "x_ticks": (list(range(len(labels))), labels), "x_tick_angle": 20.0}


def ranges_svg(campaign: Campaign) -> str | None:
    """Rig and simulated range per group: mean and Student-t 95 % interval."""
    g = campaign.groups[campaign.groups["kpi"].isin(["rig_range_km", "sim_range_km"])]
    if g.empty:
        return None
    labels = sorted({group_label(v) for v in g[campaign.by].itertuples(index=False)})
    x = {label: i for i, label in enumerate(labels)}
    chart = Chart(_width_px(len(labels)), 340, "Range per group", "", "range (km)",
                  margins_px=(58, 12, 90))
    for k, side in enumerate(_SIDES):
        sel = g[g["kpi"] == f"{side}_range_km"]
        pos = np.array([x[group_label(v)] for v in sel[campaign.by].itertuples(index=False)])
        chart.error_bars(pos + (2 * k - 1) * _OFFSET, sel["mean"], sel["ci_low"],
                         sel["ci_high"], color(side), f"{side} (mean, 95 % CI)")
    return None if chart.empty else chart.svg(**_categories(labels))


def _column(frame: pd.DataFrame, name: str) -> np.ndarray:
    return frame.get(name, pd.Series(np.nan, index=frame.index)).to_numpy(dtype=float)


def gains_svg(campaign: Campaign) -> str | None:
    """Each schedule's range gain over the dynamic one, rig and sim with 95 % intervals, and
    the paper's simulated gain."""
    c = campaign.comparison
    if c.empty:
        return None
    labels = [group_label(v) for v in c[["cycle", "schedule"]].itertuples(index=False)]
    pos = np.arange(len(labels), dtype=float)
    chart = Chart(_width_px(len(labels)), 340, "Range gain over the dynamic schedule", "",
                  "range gain over dynamic (%)", margins_px=(58, 12, 90))
    for k, side in enumerate(_SIDES):
        chart.error_bars(pos + (2 * k - 1) * _OFFSET, _column(c, f"{side}_gain_pct"),
                         _column(c, f"{side}_gain_ci_low_pct"),
                         _column(c, f"{side}_gain_ci_high_pct"), color(side), f"{side} (95 % CI)")
    chart.markers(pos, _column(c, "paper_gain_pct"), "#333", "paper (Table 2)", shape="D",
                  r_px=4.0)
    chart.hline(0.0)
    return None if chart.empty else chart.svg(**_categories(labels))


def trend_svg(campaign: Campaign, kpi: str = "rig_range_km") -> str | None:
    """`kpi` of every session in start-time order, one line per group (drift shows as a slope)."""
    s = campaign.sessions.dropna(subset=[kpi])
    if s.empty:
        return None
    title = KPI_TITLES.get(kpi, kpi)
    chart = Chart(800, 320, f"{title} over the sessions",
                  "session of the group, in start-time order", title)
    for i, (key, sel) in enumerate(s.groupby(campaign.by, dropna=False, sort=True)):
        key = key if isinstance(key, tuple) else (key,)
        chart.line(np.arange(len(sel)), sel[kpi].to_numpy(dtype=float),
                   PALETTE[i % len(PALETTE)], group_label(key), marker="o")
    return None if chart.empty else chart.svg(x_integer=True)


def campaign_figures(campaign: Campaign) -> dict[str, tuple[str, str]]:
    """{plot id: (SVG, caption)} for every campaign figure that has data."""
    made = {
        "ranges": (ranges_svg(campaign), "Range per group (mean and 95 % CI)"),
        "gains": (gains_svg(campaign), "Range gain over the dynamic schedule"),
        "trend-rig-range": (trend_svg(campaign), "Rig range over the sessions"),
        "trend-rig-energy": (trend_svg(campaign, "rig_wh_per_km"), "Rig Wh/km over the sessions"),
    }
    return {k: (svg, caption) for k, (svg, caption) in made.items() if svg is not None}
