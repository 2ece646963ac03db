"""summary.html's figures: group means with 95 % intervals, gains, and each figure over the
sessions (matplotlib, Agg, as PNG bytes)."""

import numpy as np
import pandas as pd

from rigval.analysis.campaign_stats import Campaign

from .campaign_tables import KPI_TITLES, group_label
from .escape import plain_text
from .plots import new_figure, png_bytes, rgb

_SIDES = ("rig", "sim")


def ranges_png(campaign: Campaign) -> bytes | None:
    """Rig and simulated range per group: mean and Student-t 95 % interval."""
    g = campaign.groups[campaign.groups["kpi"].isin(["rig_range_km", "sim_range_km"])]
    if g.empty:
        return None
    labels = sorted({group_label(v) for v in g[campaign.by].itertuples(index=False)})
    x = {label: i for i, label in enumerate(labels)}
    fig = new_figure(max(5.0, 0.9 * len(labels) + 2), 3.4)
    ax = fig.add_subplot()
    for k, side in enumerate(_SIDES):
        sel = g[g["kpi"] == f"{side}_range_km"]
        pos = np.array([x[group_label(v)] for v in sel[campaign.by].itertuples(index=False)])
        mean = sel["mean"].to_numpy(dtype=float)
        err = np.vstack([mean - sel["ci_low"], sel["ci_high"] - mean])
        ax.errorbar(pos + (k - 0.5) * 0.2, mean, yerr=np.nan_to_num(err), fmt="o", capsize=4,
                    color=rgb(side), label=f"{side} (mean, 95 % CI)")  # fmt: skip
    ax.set_xticks(range(len(labels)), [plain_text(s) for s in labels], rotation=20, ha="right")
    ax.set_ylabel("range (km)")
    ax.set_title("Range per group", loc="left", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return png_bytes(fig)


def gains_png(campaign: Campaign) -> bytes | None:
    """Each schedule's range gain over the dynamic one, rig and sim with 95 % intervals, and
    the paper's simulated gain."""
    c = campaign.comparison
    if c.empty:
        return None
    labels = [group_label(v) for v in c[["cycle", "schedule"]].itertuples(index=False)]
    pos = np.arange(len(labels))
    fig = new_figure(max(5.0, 0.9 * len(labels) + 2), 3.4)
    ax = fig.add_subplot()
    for k, side in enumerate(_SIDES):
        gain = c.get(f"{side}_gain_pct", pd.Series(np.nan, index=c.index)).to_numpy(dtype=float)
        low = c.get(f"{side}_gain_ci_low_pct", pd.Series(np.nan, index=c.index)).to_numpy(float)
        high = c.get(f"{side}_gain_ci_high_pct", pd.Series(np.nan, index=c.index)).to_numpy(float)
        err = np.nan_to_num(np.vstack([gain - low, high - gain]))
        ax.errorbar(pos + (k - 0.5) * 0.2, gain, yerr=err, fmt="o", capsize=4, color=rgb(side),
                    label=f"{side} (95 % CI)")  # fmt: skip
    ax.scatter(pos, c["paper_gain_pct"], marker="D", color="0.2", label="paper (Table 2)")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xticks(pos, [plain_text(s) for s in labels], rotation=20, ha="right")
    ax.set_ylabel("range gain over dynamic (%)")
    ax.set_title("Range gain over the dynamic schedule", loc="left", fontsize=10)
    ax.grid(alpha=0.3)
    fig.legend(loc="outside upper right", fontsize=8, ncols=3, frameon=False)
    return png_bytes(fig)


def trend_png(campaign: Campaign, kpi: str = "rig_range_km") -> bytes | None:
    """`kpi` of every session in start-time order, one line per group (drift shows as a slope)."""
    s = campaign.sessions.dropna(subset=[kpi])
    if s.empty:
        return None
    fig = new_figure(8, 3.2)
    ax = fig.add_subplot()
    for key, sel in s.groupby(campaign.by, dropna=False, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        ax.plot(np.arange(len(sel)), sel[kpi].to_numpy(dtype=float), "o-", ms=4, lw=1,
                label=plain_text(group_label(key)))  # fmt: skip
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("session of the group, in start-time order")
    ax.set_ylabel(KPI_TITLES.get(kpi, kpi))
    ax.set_title(f"{KPI_TITLES.get(kpi, kpi)} over the sessions", loc="left", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncols=3)
    return png_bytes(fig)


def campaign_pngs(campaign: Campaign) -> dict[str, tuple[bytes, str]]:
    """{plot id: (PNG, caption)} for every campaign figure that has data."""
    made = {
        "ranges": (ranges_png(campaign), "Range per group (mean and 95 % CI)"),
        "gains": (gains_png(campaign), "Range gain over the dynamic schedule"),
        "trend-rig-range": (trend_png(campaign), "Rig range over the sessions"),
        "trend-rig-energy": (trend_png(campaign, "rig_wh_per_km"), "Rig Wh/km over the sessions"),
    }
    return {k: (png, caption) for k, (png, caption) in made.items() if png is not None}
