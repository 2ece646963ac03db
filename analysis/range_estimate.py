"""Driving range from a test: the paper's SOC extrapolation (Table 3) and an energy-based
range in the spirit of SAE J1634 (usable DC energy / DC energy per km)."""

from rigval.analysis.soc import SOC_WINDOW_PCT
from rigval.sims.soc_window import soc_window_range_km


def extrapolated_range_km(
    distance_km: float,
    soc_start_pct: float,
    soc_end_pct: float,
    *,
    soc_window_pct: tuple[float, float] = SOC_WINDOW_PCT,
) -> float:
    """Paper Table 3 over the SOC window (`soc_window_range_km`); ValueError when the SOC
    did not fall."""
    range_km = soc_window_range_km(distance_km, soc_start_pct, soc_end_pct, soc_window_pct)
    if range_km is None:
        raise ValueError(
            f"SOC did not fall ({soc_start_pct:.3f} -> {soc_end_pct:.3f} %): no range to extrapolate"
        )
    return range_km


def usable_energy_kwh(
    energy_kwh: float, *, soc_window_pct: tuple[float, float] = SOC_WINDOW_PCT
) -> float:
    """Usable DC energy of the pack over the SOC window (nominal energy x window share)."""
    return energy_kwh * (soc_window_pct[1] - soc_window_pct[0]) / 100.0


def energy_range_km(dc_energy_kwh: float, distance_km: float, usable_kwh: float) -> float:
    """SAE J1634 spirit: range = usable DC energy / (DC energy consumed per km)."""
    if not (dc_energy_kwh > 0 and distance_km > 0):
        raise ValueError(
            f"need positive DC energy and distance (got {dc_energy_kwh:.4f} kWh, {distance_km:.4f} km)"
        )
    return usable_kwh / (dc_energy_kwh / distance_km)
