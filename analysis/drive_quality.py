"""Drive quality of a rig (or driver) against the target cycle: SAE J2951 ratings and the
40 CFR 600.109 speed-tolerance violations, and the report's sections of them."""

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from numpy.lib.stride_tricks import sliding_window_view

from rigval.base.constants import KMH_PER_MPS

J2951_RATE_HZ = 10.0  # SAE J2951: both traces resampled to 10 Hz
J2951_SMOOTH_POINTS = 5  # centred moving average, applied twice
J2951_SMOOTH_PASSES = 2
J2951_ZERO_SPEED_MPS = 0.03  # smoothed speeds at or below this are zero
J2951_MASS_FACTOR = 1.015  # effective mass M_e = 1.015 * ETW (rotating inertia)
# 40 CFR 600.109(b): 2 mph above/below the highest/lowest target within +-1 s; shorter
# excursions than 2 s are allowed.
TOLERANCE_KMH = 2 * 1.609344
TOLERANCE_WINDOW_S = 1.0
TOLERANCE_ALLOWED_S = 2.0


@dataclass(frozen=True)
class J2951Ratings:
    """SAE J2951 ratings of the driven trace against the target, in % (RMSSE in km/h)."""

    er_pct: float
    dr_pct: float
    eer_pct: float
    ascr_pct: float
    iwr_pct: float
    rmsse_kmh: float

    def to_dict(self) -> dict:
        return asdict(self)


def _resample_10hz(time_s: np.ndarray, *traces: np.ndarray) -> list[np.ndarray]:
    t = np.asarray(time_s, dtype=np.float64)
    if t.ndim != 1 or t.size < 3 or np.any(np.diff(t) <= 0):
        raise ValueError("time_s must be increasing with at least 3 samples")
    dt = 1.0 / J2951_RATE_HZ
    grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1) * dt
    out = [grid]
    for y in traces:
        y = np.asarray(y, dtype=np.float64)
        if y.shape != t.shape:
            raise ValueError("speed traces must have the length of time_s")
        if not np.all(np.isfinite(y)):
            raise ValueError("speed traces must be finite (fill or drop NaN first)")
        out.append(np.interp(grid, t, y))
    return out


def _centred_moving_average(y: np.ndarray, points: int) -> np.ndarray:
    """Centred moving average; near the ends the window shrinks symmetrically."""
    half = points // 2
    c = np.concatenate(([0.0], np.cumsum(y)))
    idx = np.arange(y.size)
    reach = np.minimum(np.minimum(idx, y.size - 1 - idx), half)
    return (c[idx + reach + 1] - c[idx - reach]) / (2 * reach + 1)


def _j2951_terms(v_kmh: np.ndarray, f0: float, f1: float, f2: float, etw_kg: float) -> dict:
    v = v_kmh / KMH_PER_MPS
    for _ in range(J2951_SMOOTH_PASSES):
        v = _centred_moving_average(v, J2951_SMOOTH_POINTS)
    v = np.where(v <= J2951_ZERO_SPEED_MPS, 0.0, v)
    dt = 1.0 / J2951_RATE_HZ
    a = np.zeros_like(v)
    a[1:-1] = (v[2:] - v[:-2]) / (2 * dt)
    d = v * dt
    f_inertia = J2951_MASS_FACTOR * etw_kg * a
    f_road = f0 + f1 * v + f2 * v**2
    return {
        "v_kmh": v * KMH_PER_MPS,
        "ce": float(np.sum(np.maximum(f_road + f_inertia, 0.0) * d)),
        "iw": float(np.sum(np.where(f_inertia >= 0, f_inertia * d, 0.0))),
        "asc": float(np.sum(np.abs(a)) * dt),
        "distance": float(np.sum(d)),
    }


def _pct(driven: float, target: float) -> float:
    return 100.0 * (driven - target) / target if target != 0 else float("nan")


def j2951(
    time_s: np.ndarray,
    target_kmh: np.ndarray,
    driven_kmh: np.ndarray,
    *,
    f0_n: float,
    f1_n_per_mps: float,
    f2_n_per_mps2: float,
    etw_kg: float,
) -> J2951Ratings:
    """SAE J2951 drive-quality ratings of `driven_kmh` against `target_kmh` (one time base).

    Road load F = f0 + f1*v + f2*v^2 (N, v in m/s), ETW the equivalent test weight.
    """
    _, target, driven = _resample_10hz(time_s, target_kmh, driven_kmh)
    tt = _j2951_terms(target, f0_n, f1_n_per_mps, f2_n_per_mps2, etw_kg)
    dd = _j2951_terms(driven, f0_n, f1_n_per_mps, f2_n_per_mps2, etw_kg)
    er = _pct(dd["ce"], tt["ce"])
    dr = _pct(dd["distance"], tt["distance"])
    eer = 100.0 * (1.0 - (dr / 100 + 1.0) / (er / 100 + 1.0))
    return J2951Ratings(
        er_pct=er,
        dr_pct=dr,
        eer_pct=eer,
        ascr_pct=_pct(dd["asc"], tt["asc"]),
        iwr_pct=_pct(dd["iw"], tt["iw"]),
        rmsse_kmh=float(np.sqrt(np.mean((dd["v_kmh"] - tt["v_kmh"]) ** 2))),
    )


def speed_tolerance_violations(
    time_s: np.ndarray,
    target_kmh: np.ndarray,
    driven_kmh: np.ndarray,
    *,
    tolerance_kmh: float = TOLERANCE_KMH,
    window_s: float = TOLERANCE_WINDOW_S,
    allowed_s: float = TOLERANCE_ALLOWED_S,
) -> list[dict]:
    """Spans where the driven speed leaves the 40 CFR 600.109 band for `allowed_s` or longer.

    The band at time t: [min target within t +- window_s - tol, max target within it + tol],
    evaluated on a 10 Hz raster. Each violation: start_s, end_s, duration_s, side
    ("above"/"below"), max_excess_kmh (beyond the band).
    """
    grid, target, driven = _resample_10hz(time_s, target_kmh, driven_kmh)
    dt = 1.0 / J2951_RATE_HZ
    size = 2 * int(round(window_s / dt)) + 1
    # the target within +- window_s, the ends held (scipy.ndimage's min/max filters, "nearest",
    # exactly, without importing scipy.ndimage)
    window = sliding_window_view(np.pad(target, size // 2, mode="edge"), size)
    upper = window.max(axis=1) + tolerance_kmh
    lower = window.min(axis=1) - tolerance_kmh
    excess = np.where(driven > upper, driven - upper, np.where(driven < lower, lower - driven, 0))
    side = np.where(driven > upper, 1, np.where(driven < lower, -1, 0))
    # runs of equal nonzero side
    change = np.flatnonzero(np.diff(np.concatenate(([0], side, [0]))) != 0)
    violations = []
    for start, stop in zip(change[:-1], change[1:], strict=True):
        if side[start] == 0:
            continue
        duration = (stop - start) * dt
        if duration + 1e-9 < allowed_s:
            continue
        violations.append(
            {
                "start_s": float(grid[start]),
                "end_s": float(grid[start] + duration),
                "duration_s": float(duration),
                "side": "above" if side[start] > 0 else "below",
                "max_excess_kmh": float(np.max(excess[start:stop])),
            }
        )
    return violations


def road_load(vehicle) -> dict:
    """SAE J2951 road-load coefficients from the vehicle model: F0 = m g f, F2 = rho Cd A / 2."""
    rl = vehicle.road_load
    return {
        "f0_n": vehicle.mass_kg * rl.gravity_m_s2 * rl.rolling_resistance,
        "f1_n_per_mps": 0.0,
        "f2_n_per_mps2": 0.5 * rl.air_density_kg_m3 * rl.drag_coefficient * rl.frontal_area_m2,
        "etw_kg": vehicle.mass_kg,
    }


def speed_pair(aligned: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(time_s, target, rig speed) where both speeds are finite; None with 10 samples or fewer."""
    if "rig.vehicle_speed_kmh" not in aligned:
        return None
    target = aligned["target_speed_kmh"].to_numpy(dtype=float)
    v = aligned["rig.vehicle_speed_kmh"].to_numpy(dtype=float)
    ok = np.isfinite(v) & np.isfinite(target)
    if ok.sum() <= 10:
        return None
    return aligned["time_s"].to_numpy()[ok], target[ok], v[ok]


def j2951_section(aligned: pd.DataFrame, vehicle) -> dict | None:
    """SAE J2951 of the rig's speed on a frame (report dict); None without a vehicle or speeds."""
    pair = speed_pair(aligned)
    if pair is None or vehicle is None:
        return None
    return j2951(*pair, **road_load(vehicle)).to_dict()


def drive_quality_section(aligned: pd.DataFrame, vehicle, warnings: list[str]) -> dict:
    """The rig's speed against the target: SAE J2951 (needs the vehicle's road load) and the
    speed-tolerance violations."""
    out: dict = {"j2951": None, "speed_violations": None}
    target = aligned["target_speed_kmh"].to_numpy(dtype=float)
    if not np.isfinite(target).any() or "rig.vehicle_speed_kmh" not in aligned:
        warnings.append("no target speed or rig vehicle speed: drive quality not rated")
        return out
    pair = speed_pair(aligned)
    if pair is None:
        return out
    if vehicle is not None:
        out["j2951"] = j2951(*pair, **road_load(vehicle)).to_dict()
    else:
        warnings.append("no vehicle model: SAE J2951 (needs road load) not computed")
    found = speed_tolerance_violations(*pair)
    out["speed_violations"] = {
        "count": len(found),
        "total_s": float(sum(x["duration_s"] for x in found)),
        "violations": found,
    }
    return out
