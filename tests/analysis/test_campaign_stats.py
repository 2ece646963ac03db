"""Campaign statistics on hand-computable groups: means, t intervals, Welch gains, outliers."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from rigval.analysis.campaign_stats import (
    gains,
    group_stats,
    outliers,
    paper_comparison,
    robust_z,
    trends,
    with_kpis,
)

BY = ["cycle", "schedule"]


def _frame(groups: dict[tuple[str, str], list[float]], kpi: str = "rig_range_km") -> pd.DataFrame:
    rows = [
        {"session": f"{c}-{s}-{i}", "cycle": c, "schedule": s, kpi: v}
        for (c, s), values in groups.items()
        for i, v in enumerate(values)
    ]
    return pd.DataFrame(rows)


DYNAMIC = [100.0, 102.0, 104.0]  # mean 102, std 2
ECONOMIC = [105.0, 107.0, 109.0, 111.0]  # mean 108, std sqrt(20/3)


def test_range_is_the_soc_extrapolation_else_the_energy_range():
    summary = pd.DataFrame(
        {"session": ["a", "b"], "range_km": [120.0, None], "range_energy_km": [118.0, 117.0]}
    )
    assert list(with_kpis(summary)["rig_range_km"]) == [120.0, 117.0]
    assert with_kpis(summary)["sim_wh_per_km"].isna().all()  # absent KPIs become NaN


def test_group_means_and_t_interval_by_hand():
    frame = _frame({("NEDC", "dynamic"): DYNAMIC, ("NEDC", "economic"): ECONOMIC})
    g = group_stats(frame, BY, ["rig_range_km"]).set_index("schedule")
    assert g.loc["dynamic", "n"] == 3 and g.loc["economic", "n"] == 4
    assert g.loc["dynamic", "mean"] == pytest.approx(102.0)
    assert g.loc["dynamic", "std"] == pytest.approx(2.0)
    # t(0.975, 2 dof) = 4.302653 (table value): 102 +/- 4.302653 * 2 / sqrt(3)
    half = 4.302653 * 2.0 / math.sqrt(3.0)
    assert g.loc["dynamic", "ci_low"] == pytest.approx(102.0 - half, abs=1e-5)
    assert g.loc["dynamic", "ci_high"] == pytest.approx(102.0 + half, abs=1e-5)
    # t(0.975, 3 dof) = 3.182446
    half = 3.182446 * math.sqrt(20.0 / 3.0) / 2.0
    assert g.loc["economic", "ci_low"] == pytest.approx(108.0 - half, abs=1e-5)


def test_a_single_session_has_no_interval():
    g = group_stats(_frame({("UDDS", "dynamic"): [99.0]}), BY, ["rig_range_km"])
    assert g.loc[0, "n"] == 1 and g.loc[0, "mean"] == 99.0
    assert np.isnan(g.loc[0, "ci_low"]) and np.isnan(g.loc[0, "ci_high"])


def test_welch_gain_interval_and_p_value_by_hand():
    frame = _frame({("NEDC", "dynamic"): DYNAMIC, ("NEDC", "economic"): ECONOMIC})
    g = gains(group_stats(frame, BY, ["rig_range_km"]), BY, ["rig_range_km"])
    assert len(g) == 1
    row = g.iloc[0]
    assert row["schedule"] == "economic" and row["cycle"] == "NEDC"
    assert (row["n"], row["n_baseline"]) == (4, 3)
    assert row["gain_pct"] == pytest.approx(100.0 * (108.0 / 102.0 - 1.0))
    # Welch: se^2 = (20/3)/4 + 4/3 = 3, t = 6 / sqrt(3);
    # df = 3^2 / ((5/3)^2 / 3 + (4/3)^2 / 2) = 9 / (25/27 + 8/9) = 243 / 49
    df = 243.0 / 49.0
    t = 6.0 / math.sqrt(3.0)
    assert row["p_value"] == pytest.approx(2.0 * stats.t.sf(t, df), rel=1e-9)
    assert row["p_value"] == pytest.approx(0.018202, abs=1e-6)  # the value, not only the formula
    assert row["p_value"] == pytest.approx(
        stats.ttest_ind(ECONOMIC, DYNAMIC, equal_var=False).pvalue, rel=1e-9
    )
    half = stats.t.ppf(0.975, df) * math.sqrt(3.0)
    assert row["gain_ci_low_pct"] == pytest.approx(100.0 * (6.0 - half) / 102.0)
    assert row["gain_ci_high_pct"] == pytest.approx(100.0 * (6.0 + half) / 102.0)
    assert row["gain_ci_low_pct"] > 0  # significant at 95 %


def test_gains_need_the_factor_and_a_baseline():
    frame = _frame({("NEDC", "economic"): ECONOMIC, ("NEDC", "general"): DYNAMIC})
    assert gains(group_stats(frame, BY, ["rig_range_km"]), BY).empty  # no dynamic group
    assert gains(group_stats(frame, ["cycle"], ["rig_range_km"]), ["cycle"]).empty


def test_paper_comparison_beside_table_2():
    rows = _frame({("NEDC", "dynamic"): DYNAMIC, ("NEDC", "economic"): ECONOMIC})
    rows["sim_range_km"] = rows["rig_range_km"] + 1.0
    g = gains(group_stats(rows, BY, ["rig_range_km", "sim_range_km"]), BY)
    table = paper_comparison(g)
    assert list(table["schedule"]) == ["economic"]
    assert table.loc[0, "rig_gain_pct"] == pytest.approx(100 * (108 / 102 - 1))
    assert table.loc[0, "sim_gain_pct"] == pytest.approx(100 * (109 / 103 - 1))
    assert table.loc[0, "paper_gain_pct"] == pytest.approx(100 * (118.68 / 111.73 - 1))
    assert table.loc[0, "rig_n"] == 4
    assert table.loc[0, "baseline"] == "dynamic"
    inside = table.loc[0, "rig_gain_ci_low_pct"] <= table.loc[0, "sim_gain_pct"] <= table.loc[
        0, "rig_gain_ci_high_pct"]
    assert table.loc[0, "sim_gain_inside_rig_ci95"] == inside


def test_outlier_flagged_and_a_near_one_not():
    # median 10.05, MAD 0.15: z = 0.6745 * |x - 10.05| / 0.15
    base = [10.0, 10.1, 9.9, 10.2, 9.8]
    frame = _frame(
        {
            ("NEDC", "dynamic"): base + [10.8],  # z = 0.6745 * 0.75 / 0.15 = 3.3725: kept
            ("NEDC", "economic"): base + [10.85],  # z = 0.6745 * 0.80 / 0.15 = 3.597: flagged
        }
    )
    z = robust_z(frame, BY, ["rig_range_km"]).set_index("session")
    assert z.loc["NEDC-dynamic-5", "robust_z"] == pytest.approx(3.3725)
    assert z.loc["NEDC-economic-5", "robust_z"] == pytest.approx(0.6745 * 0.8 / 0.15)
    assert z.loc["NEDC-dynamic-0", "robust_z"] == pytest.approx(-0.6745 * 0.05 / 0.15)
    flagged = outliers(frame, BY, ["rig_range_km"])
    assert list(flagged["session"]) == ["NEDC-economic-5"]
    assert flagged.loc[0, "median"] == pytest.approx(10.05)


def test_zero_mad_falls_back_to_the_mean_absolute_deviation():
    frame = _frame({("NEDC", "dynamic"): [5.0, 5.0, 5.0, 5.0, 9.0]})
    z = robust_z(frame, BY, ["rig_range_km"])
    # MAD 0; mean absolute deviation 0.8: z = 4 / (1.253314 * 0.8) = 3.99
    assert list(z["robust_z"]) == pytest.approx([0, 0, 0, 0, 4 / (1.253314 * 0.8)])
    assert list(outliers(frame, BY, ["rig_range_km"])["session"]) == ["NEDC-dynamic-4"]


def test_trend_slope_over_sessions():
    frame = _frame({("NEDC", "dynamic"): [100.0, 101.0, 102.5, 103.0], ("NEDC", "eco"): [7.0]})
    t = trends(frame, BY, ["rig_range_km"]).set_index("schedule")
    # x = 0..3, y: slope = sum((x - 1.5)(y - 101.625)) / 5 = 5.25 / 5
    assert t.loc["dynamic", "slope_per_session"] == pytest.approx(1.05)
    assert t.loc["dynamic", "n"] == 4
    res = stats.linregress([0, 1, 2, 3], [100.0, 101.0, 102.5, 103.0])
    assert t.loc["dynamic", "r"] == pytest.approx(res.rvalue)
    assert t.loc["dynamic", "p_value"] == pytest.approx(res.pvalue)
    assert np.isnan(t.loc["eco", "slope_per_session"]) and np.isnan(t.loc["eco", "p_value"])
