"""Statistics across a campaign's sessions: groups, gains over a baseline, trends and outliers.

Pure functions on the batch's summary table (one row per session). Groups are the sessions
sharing the values of the group-by keys (default cycle and schedule; the seeds are the
repeats). Every figure is computed per group with pandas/scipy, no loop over sessions:

- mean, sample standard deviation and a Student-t 95 % interval of the mean;
- the gain of each schedule over the baseline (dynamic) within its cycle, in % of the
  baseline mean, with a 95 % interval of the difference of means by Welch-Satterthwaite
  (the baseline mean in the denominator is taken as exact, the usual reading of a "+3.0 %
  +/- 0.4 %" gain) and Welch's t-test p-value (unequal variances);
- trends: the least-squares slope of each figure over the sessions in start-time order;
- outliers: robust z-scores 0.6745 (x - median) / MAD within the group, |z| > 3.5
  (Iglewicz and Hoaglin); where MAD is 0, 1.253314 * mean absolute deviation replaces it.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from rigval.sims.paper import PAPER_RANGE_KM

# The figures compared across sessions: rig and simulated range, DC energy per km, and the
# simulation's DC energy difference to the rig, (sim - rig) / rig.
KPIS: tuple[str, ...] = (
    "rig_range_km",
    "sim_range_km",
    "rig_wh_per_km",
    "sim_wh_per_km",
    "energy_diff_pct",
)
GAIN_KPIS: tuple[str, ...] = ("rig_range_km", "sim_range_km", "rig_wh_per_km", "sim_wh_per_km")
DEFAULT_GROUP_BY: tuple[str, ...] = ("cycle", "schedule")
FACTOR = "schedule"  # what the gains compare, within the other group keys
BASELINE = "dynamic"  # the paper compares the economic schedule with the dynamic one
BASELINES = ("dynamic", "general")  # ... and with the general one (its Tables 2 and 3)
CONFIDENCE = 0.95
OUTLIER_Z = 3.5
MAD_FACTOR = 0.6745  # the normal distribution's MAD / sigma
MEAN_AD_FACTOR = 1.253314  # the normal distribution's sigma / mean absolute deviation


def with_kpis(summary: pd.DataFrame) -> pd.DataFrame:
    """The summary with KPIS as float columns: `rig_range_km` is the report's `range_km`
    (the SOC extrapolation from the rig's measured SOC), else its energy-based range."""
    frame = summary.copy()
    for col in ("range_km", "range_energy_km", *KPIS):
        if col not in frame:
            frame[col] = np.nan
        frame[col] = pd.to_numeric(frame[col], errors="coerce")
    frame["rig_range_km"] = frame["range_km"].fillna(frame["range_energy_km"])
    return frame


def t_half_width(se: np.ndarray, df: np.ndarray) -> np.ndarray:
    """Half-width t(CONFIDENCE, df) * se of a Student-t interval (arrays); NaN where df <= 0."""
    from scipy import stats  # ~0.6 s: only the summary's statistics use it
    df = np.asarray(df, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return stats.t.ppf(0.5 + CONFIDENCE / 2, np.where(df > 0, df, np.nan)) * se


def group_stats(
    frame: pd.DataFrame, by: Sequence[str], kpis: Sequence[str] = KPIS
) -> pd.DataFrame:
    """One row per group and KPI: n, mean, std (n - 1), ci_low, ci_high; sessions without
    the KPI (NaN) are left out of its n."""
    long = frame.melt(id_vars=list(by), value_vars=list(kpis), var_name="kpi")
    long = long.dropna(subset=["value"])
    out = long.groupby([*by, "kpi"], sort=True, dropna=False)["value"].agg(
        n="count", mean="mean", std="std"
    )
    out = out.reset_index()
    half = t_half_width(out["std"] / np.sqrt(out["n"]), out["n"] - 1)
    out["ci_low"], out["ci_high"] = out["mean"] - half, out["mean"] + half
    return out


def gains(
    groups: pd.DataFrame,
    by: Sequence[str],
    kpis: Sequence[str] = GAIN_KPIS,
    factor: str = FACTOR,
    baseline: str = BASELINE,
) -> pd.DataFrame:
    """Each factor level's gain over the baseline level within the other group keys.

    `groups` is group_stats' table. Columns: the other keys, factor, kpi, baseline, n, n_baseline,
    mean, baseline_mean, gain_pct = 100 (mean / baseline_mean - 1), gain_ci_low/high_pct
    (Welch-Satterthwaite interval of the difference, in % of baseline_mean), p_value
    (Welch's t-test). Empty without the factor among `by` or without a baseline group.
    """
    from scipy import stats  # ~0.6 s: only the summary's statistics use it
    cols = ["kpi", "n", "mean", "std"]
    if factor not in by:
        return pd.DataFrame()
    others = [k for k in by if k != factor]
    sel = groups[groups["kpi"].isin(kpis)]
    base = sel[sel[factor].astype(str) == baseline][[*others, *cols]]
    rest = sel[sel[factor].astype(str) != baseline]
    pair = rest.merge(base, on=[*others, "kpi"], suffixes=("", "_baseline"))
    if pair.empty:
        return pd.DataFrame()
    m1, s1, n1 = (pair[c].to_numpy(dtype=np.float64) for c in ("mean", "std", "n"))
    m0, s0, n0 = (pair[f"{c}_baseline"].to_numpy(dtype=np.float64) for c in ("mean", "std", "n"))
    v1, v0 = s1**2 / n1, s0**2 / n0
    se = np.sqrt(v1 + v0)
    with np.errstate(invalid="ignore", divide="ignore"):
        df = (v1 + v0) ** 2 / (v1**2 / (n1 - 1) + v0**2 / (n0 - 1))
        half = t_half_width(se, df)
        p = stats.ttest_ind_from_stats(m1, s1, n1, m0, s0, n0, equal_var=False).pvalue
    out = pair[[*others, factor, "kpi"]].copy()
    out["baseline"] = baseline
    out["n"], out["n_baseline"] = n1.astype(int), n0.astype(int)
    out["mean"], out["baseline_mean"] = m1, m0
    out["gain_pct"] = 100.0 * (m1 / m0 - 1.0)
    out["gain_ci_low_pct"] = 100.0 * (m1 - m0 - half) / m0
    out["gain_ci_high_pct"] = 100.0 * (m1 - m0 + half) / m0
    out["p_value"] = np.asarray(p, dtype=np.float64)
    return out.reset_index(drop=True)


def paper_comparison(gain_table: pd.DataFrame) -> pd.DataFrame:
    """The paper's comparison (Table 2) from the campaign: per cycle and schedule, the rig's
    and the simulation's range gain over the baseline beside the paper's simulated gain."""
    if gain_table.empty or "cycle" not in gain_table:
        return pd.DataFrame()
    ranges = gain_table[gain_table["kpi"].isin(["rig_range_km", "sim_range_km"])]
    wide = ranges.pivot_table(
        index=["cycle", FACTOR, "baseline"],
        columns="kpi",
        values=["n", "mean", "gain_pct", "gain_ci_low_pct", "gain_ci_high_pct", "p_value"],
        aggfunc="first",
    )
    wide.columns = [f"{kpi.removesuffix('_range_km')}_{v}" for v, kpi in wide.columns]
    wide = wide.reset_index()
    wide["paper_gain_pct"] = [
        _paper_gain_pct(str(c), str(s), str(b))
        for c, s, b in zip(wide["cycle"], wide[FACTOR], wide["baseline"], strict=True)
    ]
    low, high = wide.get("rig_gain_ci_low_pct"), wide.get("rig_gain_ci_high_pct")
    sim = wide.get("sim_gain_pct")
    if low is not None and high is not None and sim is not None:  # None: no rig interval
        inside = (sim >= low) & (sim <= high)
        wide["sim_gain_inside_rig_ci95"] = inside.where(low.notna() & sim.notna())
    return wide


def _paper_gain_pct(cycle: str, schedule: str, baseline: str = BASELINE) -> float:
    """The paper's simulated range gain of `schedule` over `baseline` on `cycle` (Tables 2, 3)."""
    table = PAPER_RANGE_KM.get(cycle.lower(), {})
    if schedule not in table or baseline not in table:
        return float("nan")
    return 100.0 * (table[schedule] / table[baseline] - 1.0)


def trends(frame: pd.DataFrame, by: Sequence[str], kpis: Sequence[str] = KPIS) -> pd.DataFrame:
    """Per group and KPI the least-squares slope over the group's sessions in the frame's
    order (the caller sorts by start time), in KPI units per session, its correlation r
    and the slope's two-sided p-value (n >= 3)."""
    from scipy import stats  # ~0.6 s: only the summary's statistics use it
    ranked = frame.assign(_rank=frame.groupby(list(by), dropna=False).cumcount().astype(float))
    long = ranked.melt(id_vars=[*by, "_rank"], value_vars=list(kpis), var_name="kpi")
    long = long.dropna(subset=["value"])
    long["_xy"], long["_xx"], long["_yy"] = (
        long["_rank"] * long["value"],
        long["_rank"] ** 2,
        long["value"] ** 2,
    )
    g = long.groupby([*by, "kpi"], dropna=False)
    s = g[["_rank", "value", "_xy", "_xx", "_yy"]].sum()
    n = g.size().to_numpy(dtype=np.float64)
    sxy = s["_xy"] - s["_rank"] * s["value"] / n
    sxx = s["_xx"] - s["_rank"] ** 2 / n
    syy = s["_yy"] - s["value"] ** 2 / n
    out = pd.DataFrame(index=s.index)
    out["n"] = n.astype(int)
    with np.errstate(invalid="ignore", divide="ignore"):
        out["slope_per_session"] = (sxy / sxx).where(n >= 2)
        r = (sxy / np.sqrt(sxx * syy)).clip(-1.0, 1.0).where(n >= 3)
        t = r * np.sqrt((n - 2) / (1 - r**2))
        out["r"] = r
        out["p_value"] = 2 * stats.t.sf(np.abs(t), n - 2)
    return out.reset_index()


def robust_z(frame: pd.DataFrame, by: Sequence[str], kpis: Sequence[str] = KPIS) -> pd.DataFrame:
    """Every session's robust z-score per KPI within its group (long: session, by, kpi,
    value, median, robust_z, outlier)."""
    long = frame.melt(id_vars=["session", *by], value_vars=list(kpis), var_name="kpi")
    long = long.dropna(subset=["value"])
    keys = [long[k] for k in [*by, "kpi"]]
    median = long.groupby(keys, dropna=False)["value"].transform("median")
    dev = (long["value"] - median).abs()
    mad = dev.groupby(keys, dropna=False).transform("median")
    mean_ad = dev.groupby(keys, dropna=False).transform("mean")
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(
            mad > 0,
            MAD_FACTOR * (long["value"] - median) / mad,
            (long["value"] - median) / (MEAN_AD_FACTOR * mean_ad),
        )
    long["median"] = median
    long["robust_z"] = np.where(dev == 0, 0.0, z)
    long["outlier"] = np.abs(long["robust_z"]) > OUTLIER_Z
    return long.reset_index(drop=True)


def outliers(frame: pd.DataFrame, by: Sequence[str], kpis: Sequence[str] = KPIS) -> pd.DataFrame:
    """The sessions whose |robust z| > OUTLIER_Z in their group, per KPI."""
    z = robust_z(frame, by, kpis)
    return z[z["outlier"]].drop(columns="outlier").reset_index(drop=True)


@dataclass
class Campaign:
    """Every campaign table of one batch (DataFrames as returned by the functions above)."""

    by: list[str]
    sessions: pd.DataFrame  # analysed sessions, start-time order, with the group and KPI columns
    groups: pd.DataFrame
    gains: pd.DataFrame
    comparison: pd.DataFrame
    trends: pd.DataFrame
    outliers: pd.DataFrame
    warnings: list[str] = field(default_factory=list)


def analyse_campaign(
    summary: pd.DataFrame, metadata: Sequence[dict], by: Sequence[str] = DEFAULT_GROUP_BY
) -> Campaign:
    """The campaign tables of a batch: `summary` has one row per session (summary_frame),
    `metadata` each session's metadata. A group key is the summary column of that name, else
    the metadata key; sessions that could not be analysed (ERROR) are left out."""
    by = list(by)
    frame = with_kpis(summary)
    warnings = []
    for key in by:
        if key not in frame:
            frame[key] = [(m or {}).get(key) for m in metadata]
        if frame[key].isna().all():
            warnings.append(f"--group-by {key}: no session has this metadata key")
        frame[key] = frame[key].map(lambda v: None if pd.isna(v) else str(v))
    start = pd.to_datetime(
        pd.Series([(m or {}).get("start_time") for m in metadata], index=frame.index),
        errors="coerce",
        utc=True,
    )
    frame = frame.assign(start_time=start)
    if "status" in frame:
        frame = frame[frame["status"] != "ERROR"]
    frame = frame.sort_values("start_time", kind="stable", na_position="last")
    frame = frame.reset_index(drop=True)
    groups = group_stats(frame, by)
    parts = [gains(groups, by, baseline=b) for b in BASELINES]
    parts = [part for part in parts if not part.empty]
    gain_table = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
    return Campaign(
        by,
        frame,
        groups,
        gain_table,
        paper_comparison(gain_table),
        trends(frame, by),
        outliers(frame, by),
        warnings,
    )
