"""Rig state of charge: the rig runs on a DC supply, so SOC is computed from the DC current
(coulomb counting) or the DC power (energy counting), as the paper's rig software does (§6)."""

from dataclasses import dataclass

import numpy as np

SOC_INITIAL_PCT = 95.0  # paper §6: the rig's simulated SOC starts at 95 %
SOC_WINDOW_PCT = (10.0, 95.0)  # paper §4.1: usable SOC window
CAPACITY_AH = 66.0  # paper Table 1
ENERGY_KWH = 24.55  # paper Table 1


@dataclass(frozen=True)
class BatteryRating:
    """Pack capacity and nominal energy the SOC is counted against, and the SOC window."""

    capacity_ah: float = CAPACITY_AH
    energy_kwh: float = ENERGY_KWH
    soc_min_pct: float = SOC_WINDOW_PCT[0]
    soc_max_pct: float = SOC_WINDOW_PCT[1]


def battery_rating(vehicle=None) -> BatteryRating:
    """Rating from a `rigval.sims.vehicle.Vehicle` when given (capacity, SOC window), else Table 1.

    The vehicle file gives no nominal energy, so the energy stays the paper's 24.55 kWh
    unless the battery object carries `energy_kwh`.
    """
    if vehicle is None:
        return BatteryRating()
    battery = vehicle.battery
    return BatteryRating(
        capacity_ah=float(battery.capacity_ah),
        energy_kwh=float(getattr(battery, "energy_kwh", ENERGY_KWH)),
        soc_min_pct=float(battery.soc_min_pct),
        soc_max_pct=float(battery.soc_max_pct),
    )


def _filled(time_s: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(time_s, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError("time and values must be 1-D and equal length")
    keep = np.isfinite(y)
    if not keep.any():
        raise ValueError("no finite samples to integrate")
    if not keep.all():  # bridge missing samples linearly rather than count them as zero
        y = np.interp(t, t[keep], y[keep])
    return t, y


def cumulative_integral(time_s: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Trapezoidal running integral (same length as the input, starting at 0)."""
    t, y = _filled(time_s, values)
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


def soc_from_current(
    time_s: np.ndarray,
    dc_current_a: np.ndarray,
    *,
    soc0_pct: float = SOC_INITIAL_PCT,
    capacity_ah: float = CAPACITY_AH,
) -> np.ndarray:
    """Coulomb counting: SOC = SOC_0 - 100 * int(I dt) / (3600 * Q_Ah), + I = discharge."""
    return soc0_pct - 100.0 * cumulative_integral(time_s, dc_current_a) / (3600.0 * capacity_ah)


def soc_from_power(
    time_s: np.ndarray,
    dc_power_kw: np.ndarray,
    *,
    soc0_pct: float = SOC_INITIAL_PCT,
    energy_kwh: float = ENERGY_KWH,
) -> np.ndarray:
    """Energy counting: SOC = SOC_0 - 100 * int(P dt) / E_nominal, + P = discharge."""
    return soc0_pct - 100.0 * cumulative_integral(time_s, dc_power_kw) / (3600.0 * energy_kwh)


def dc_energy_kwh(time_s: np.ndarray, dc_power_kw: np.ndarray) -> float:
    """Net DC energy drawn over the trace (discharge positive), kWh."""
    return float(cumulative_integral(time_s, dc_power_kw)[-1] / 3600.0)


def clipped_at_empty(time_s: np.ndarray, soc_pct: np.ndarray) -> tuple[np.ndarray, float | None]:
    """A counted SOC floored at 0 % and the first time it fell below (None if never): a count
    below empty means a wrong capacity, energy or current sign, which the caller reports."""
    soc = np.asarray(soc_pct, dtype=np.float64)
    below = np.flatnonzero(soc < 0.0)
    if not below.size:
        return soc, None
    return np.maximum(soc, 0.0), float(np.asarray(time_s, dtype=np.float64)[below[0]])
