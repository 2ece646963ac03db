"""Motor operating points: time- and energy-weighted distribution over a speed x torque
grid (paper Figs 12-13) and the mean motor efficiency, for one trace."""

from dataclasses import dataclass

import numpy as np

from rigval.base.constants import RPM_PER_RAD_S

SPEED_STEP_RPM = 500.0
TORQUE_STEP_NM = 15.0
DEFAULT_MAX_SPEED_RPM = 9000.0  # paper Table 1
DEFAULT_MAX_TORQUE_NM = 255.0  # paper Table 1
MIN_POWER_W = 100.0  # samples below this shaft power (idle, coasting) carry no efficiency


@dataclass
class OperatingPoints:
    """Grid edges and, per side ("rig"/"sim"), time (s) and energy (kWh of |shaft power|)
    per cell, shape (len(speed_edges)-1, len(torque_edges)-1), plus the summary figures."""

    speed_edges_rpm: np.ndarray
    torque_edges_nm: np.ndarray
    time_s: dict[str, np.ndarray]
    energy_kwh: dict[str, np.ndarray]
    summary: dict[str, dict]


def default_edges(vehicle=None) -> tuple[np.ndarray, np.ndarray]:
    """500 rpm x 15 Nm cells covering the motor envelope (both torque quadrants)."""
    n_max = vehicle.motor.max_speed_rpm if vehicle is not None else DEFAULT_MAX_SPEED_RPM
    t_max = vehicle.motor.peak_torque_nm if vehicle is not None else DEFAULT_MAX_TORQUE_NM
    speed = np.arange(0.0, n_max + SPEED_STEP_RPM, SPEED_STEP_RPM)
    t_top = np.ceil(t_max / TORQUE_STEP_NM) * TORQUE_STEP_NM
    torque = np.arange(-t_top, t_top + TORQUE_STEP_NM / 2, TORQUE_STEP_NM)
    return speed, torque


def model_efficiency(vehicle):
    """The simulator's motor efficiency model `f(speed_rpm, torque_nm)` for a vehicle, or
    None when rigval.sims.motor is not available."""
    try:
        from rigval.sims import motor as sim_motor
    except ImportError:
        return None
    table = sim_motor.efficiency_map(vehicle.motor)
    return lambda n, t: sim_motor.efficiency(n, t, vehicle.motor, table)


def distribution(
    time_s: np.ndarray,
    speed_rpm: np.ndarray,
    torque_nm: np.ndarray,
    speed_edges: np.ndarray,
    torque_edges: np.ndarray,
    efficiency: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Time and |shaft energy| per grid cell, and time-/energy-weighted mean efficiency of
    the samples delivering at least MIN_POWER_W (NaN samples are left out)."""
    t = np.asarray(time_s, dtype=float)
    n = np.asarray(speed_rpm, dtype=float)
    q = np.asarray(torque_nm, dtype=float)
    dt = np.gradient(t) if t.size > 1 else np.zeros_like(t)
    ok = np.isfinite(n) & np.isfinite(q) & np.isfinite(dt)
    n_abs = np.abs(n[ok])
    power_w = np.abs(n_abs / RPM_PER_RAD_S * q[ok])
    time_grid, _, _ = np.histogram2d(n_abs, q[ok], bins=(speed_edges, torque_edges), weights=dt[ok])
    energy_w_s = power_w * dt[ok]
    energy_grid, _, _ = np.histogram2d(
        n_abs, q[ok], bins=(speed_edges, torque_edges), weights=energy_w_s / 3.6e6
    )
    motoring = q[ok] > 0
    summary = {
        "time_s": float(np.sum(dt[ok])),
        "motoring_energy_kwh": float(np.sum(energy_w_s[motoring]) / 3.6e6),
        "generating_energy_kwh": float(np.sum(energy_w_s[~motoring]) / 3.6e6),
        "mean_efficiency_time": None,
        "mean_efficiency_energy": None,
    }
    if efficiency is not None:
        eta = np.asarray(efficiency, dtype=float)[ok]
        use = (power_w >= MIN_POWER_W) & np.isfinite(eta)
        if use.any():
            w_t = dt[ok][use]
            w_e = energy_w_s[use]
            summary["mean_efficiency_time"] = float(np.sum(eta[use] * w_t) / np.sum(w_t))
            summary["mean_efficiency_energy"] = float(np.sum(eta[use] * w_e) / np.sum(w_e))
    return time_grid, energy_grid, summary


def operating_points(aligned, vehicle=None, efficiency_fn=None) -> OperatingPoints | None:
    """Distributions for the rig and sim traces of an aligned frame (rig./sim.motor_speed_rpm,
    .motor_torque_nm). Efficiency: `efficiency_fn(speed, torque)` (the simulator's model) when
    given, else the trace's own motor_efficiency column, else none."""
    speed_edges, torque_edges = default_edges(vehicle)
    t = aligned["time_s"].to_numpy(dtype=float)
    times, energies, summaries = {}, {}, {}
    for side in ("rig", "sim"):
        sc, tc = f"{side}.motor_speed_rpm", f"{side}.motor_torque_nm"
        if sc not in aligned or tc not in aligned:
            continue
        n = aligned[sc].to_numpy(dtype=float)
        q = aligned[tc].to_numpy(dtype=float)
        source = None
        if efficiency_fn is not None:
            eta = np.full_like(n, np.nan)
            ok = np.isfinite(n) & np.isfinite(q)
            eta[ok] = efficiency_fn(np.abs(n[ok]), q[ok])
            source = "rigval.sims.motor"
        elif f"{side}.motor_efficiency" in aligned:
            eta = aligned[f"{side}.motor_efficiency"].to_numpy(dtype=float)
            source = "recorded motor_efficiency"
        else:
            eta = None
        times[side], energies[side], summaries[side] = distribution(
            t, n, q, speed_edges, torque_edges, eta
        )
        summaries[side]["efficiency_source"] = source
    if not times:
        return None
    return OperatingPoints(speed_edges, torque_edges, times, energies, summaries)
