"""Figures the acceptance criteria need that report.json may not carry: the simulation's range.

The simulated range uses the paper's Table 3 extrapolation on the sim's SOC and distance in
the aligned traces over the vehicle's SOC window (the report's `soc.window_pct`): the one
formula of the rig's `range_km` (`rigval.sims.soc_window.soc_window_range_km`).
"""

from typing import Any

import numpy as np
import pandas as pd

from rigval.analysis.soc import SOC_WINDOW_PCT
from rigval.sims.soc_window import soc_window_range_km


def extrapolated_range_km(distance_km: float, soc_start_pct: float, soc_end_pct: float,
                          soc_window_pct: tuple[float, float] = SOC_WINDOW_PCT) -> float:
    """`soc_window_range_km`, NaN when it is undefined (SOC did not fall, non-finite input)."""
    if not np.isfinite([distance_km, soc_start_pct, soc_end_pct]).all():
        return float("nan")
    range_km = soc_window_range_km(distance_km, soc_start_pct, soc_end_pct, soc_window_pct)
    return float("nan") if range_km is None else float(range_km)


def sim_range_km(aligned: pd.DataFrame,
                 soc_window_pct: tuple[float, float] = SOC_WINDOW_PCT) -> float:
    """The simulation's extrapolated range from sim.soc_pct and sim.vehicle_speed_kmh over
    the SOC window; NaN if absent."""
    if "sim.soc_pct" not in aligned or "time_s" not in aligned:
        return float("nan")
    soc = aligned["sim.soc_pct"].to_numpy(dtype=np.float64)
    t = aligned["time_s"].to_numpy(dtype=np.float64)
    ok = np.isfinite(soc)
    if ok.sum() < 2:
        return float("nan")
    if "sim.distance_km" in aligned and np.isfinite(aligned["sim.distance_km"]).sum() >= 2:
        d = aligned["sim.distance_km"].to_numpy(dtype=np.float64)
        dist = float(np.nanmax(d) - np.nanmin(d))
    elif "sim.vehicle_speed_kmh" in aligned:
        v = np.nan_to_num(aligned["sim.vehicle_speed_kmh"].to_numpy(dtype=np.float64))
        dist = float(np.trapezoid(v, t) / 3600.0)
    else:
        return float("nan")
    return extrapolated_range_km(dist, float(soc[ok][0]), float(soc[ok][-1]), soc_window_pct)


def range_vs_sim(report: dict[str, Any], aligned: pd.DataFrame) -> dict[str, Any]:
    """{'sim_range_km', 'difference_pct'}: (sim - rig) / rig like energy.difference_pct; the
    window is the analysed vehicle's (`soc.window_pct`), the paper's for a report without it."""
    rig = report.get("range_km")
    window = tuple((report.get("soc") or {}).get("window_pct") or SOC_WINDOW_PCT)
    sim = sim_range_km(aligned, window)
    diff = None
    if isinstance(rig, int | float) and np.isfinite(rig) and rig > 0 and np.isfinite(sim):
        diff = float((sim - rig) / rig * 100.0)
    return {"sim_range_km": sim if np.isfinite(sim) else None, "difference_pct": diff}


def with_derived(report: dict[str, Any], aligned: pd.DataFrame) -> dict[str, Any]:
    """A copy of the report with `range_vs_sim` added unless the analysis already wrote it."""
    out = dict(report)
    if "range_vs_sim" not in out:
        out["range_vs_sim"] = range_vs_sim(report, aligned)
    return out
