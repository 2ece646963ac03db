"""The campaign's tables as rows of strings, for summary.html, summary.md and summary.rrd.

Each function takes a table of `rigval.analysis.campaign_stats` and returns `(header, rows)`
like `tables`; the renderers escape the cells (group values come from recordings).
"""

from collections.abc import Sequence

import pandas as pd

from .tables import Table, fmt

KPI_TITLES = {
    "rig_range_km": "rig range (km)",
    "sim_range_km": "sim range (km)",
    "rig_wh_per_km": "rig DC energy (Wh/km)",
    "sim_wh_per_km": "sim DC energy (Wh/km)",
    "energy_diff_pct": "DC energy, (sim - rig) / rig (%)",
}


def _cell(value) -> str:
    return fmt(None if value is None or pd.isna(value) else value)


def _interval(low, high) -> str:
    return "-" if pd.isna(low) or pd.isna(high) else f"{fmt(float(low))} ... {fmt(float(high))}"


def group_label(values: Sequence) -> str:
    """A group's name: its key values joined by ' / ' ('-' for a missing one)."""
    return " / ".join("-" if v is None or pd.isna(v) else str(v) for v in values)


def comparison_table(comparison: pd.DataFrame) -> Table:
    """The paper's comparison: per cycle and schedule the rig's and the simulation's range
    gain over a baseline schedule with its 95 % interval and p-value, beside the paper's, and
    whether the simulation's gain lies inside the rig's interval."""
    header = [
        "cycle", "schedule", "over", "n", "rig range (km)", "rig gain (%)", "95 % CI (%)", "p",
        "sim range (km)", "sim gain (%)", "95 % CI (%)", "p", "paper gain (%)",
        "sim inside rig CI",
    ]  # fmt: skip
    rows = [
        [
            _cell(r["cycle"]),
            _cell(r["schedule"]),
            _cell(r.get("baseline")),
            _cell(r.get("rig_n")),
            _cell(r.get("rig_mean")),
            _cell(r.get("rig_gain_pct")),
            _interval(r.get("rig_gain_ci_low_pct"), r.get("rig_gain_ci_high_pct")),
            _cell(r.get("rig_p_value")),
            _cell(r.get("sim_mean")),
            _cell(r.get("sim_gain_pct")),
            _interval(r.get("sim_gain_ci_low_pct"), r.get("sim_gain_ci_high_pct")),
            _cell(r.get("sim_p_value")),
            _cell(r.get("paper_gain_pct")),
            _inside(r.get("sim_gain_inside_rig_ci95")),
        ]
        for r in comparison.to_dict("records")
    ]
    return header, rows


def _inside(value) -> str:
    """yes / no, or - where there is no rig interval to test against."""
    if value is None or (isinstance(value, float) and value != value):
        return "-"
    return "yes" if bool(value) else "no"


def _kpi_rows(
    frame: pd.DataFrame, by: Sequence[str], columns: Sequence, lead: Sequence[str] = ()
) -> list[list[str]]:
    """Per row of a long campaign table: the `lead` columns, the group keys, the figure's
    title, then `columns` (a name: the cell; a (low, high) pair of names: the interval)."""
    return [
        [
            *[_cell(r[k]) for k in (*lead, *by)],
            KPI_TITLES.get(r["kpi"], r["kpi"]),
            *[_interval(r[c[0]], r[c[1]]) if isinstance(c, tuple) else _cell(r[c]) for c in columns],
        ]
        for r in frame.to_dict("records")
    ]


def groups_table(groups: pd.DataFrame, by: Sequence[str]) -> Table:
    """One row per group and KPI: n, mean, standard deviation, Student-t 95 % interval."""
    header = [*by, "figure", "n", "mean", "std", "95 % CI"]
    return header, _kpi_rows(groups, by, ["n", "mean", "std", ("ci_low", "ci_high")])


def outliers_table(outliers: pd.DataFrame, by: Sequence[str]) -> Table:
    """The flagged sessions: group, figure, value, group median, robust z."""
    header = ["session", *by, "figure", "value", "group median", "robust z"]
    return header, _kpi_rows(outliers, by, ["value", "median", "robust_z"], lead=["session"])


def trends_table(trends: pd.DataFrame, by: Sequence[str]) -> Table:
    """Per group and figure: sessions, slope per session (start-time order), r, p-value."""
    header = [*by, "figure", "n", "slope per session", "r", "p"]
    return header, _kpi_rows(trends, by, ["n", "slope_per_session", "r", "p_value"])
