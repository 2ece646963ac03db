"""The paper's SOC-window range extrapolation (Table 3), the one formula the simulator's
summary, the rig's range and the simulation's range in the reports all use."""


def soc_window_range_km(distance_km: float, soc_start_pct: float, soc_end_pct: float,
                        soc_window_pct: tuple[float, float]) -> float | None:
    """R = D * (SOC_max - SOC_min) / (SOC_start - SOC_end) over the vehicle's window
    (SOC_min, SOC_max); None when the SOC did not fall (nothing to extrapolate from)."""
    used = soc_start_pct - soc_end_pct
    if not used > 0:
        return None
    return distance_km * (soc_window_pct[1] - soc_window_pct[0]) / used
