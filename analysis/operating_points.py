"""Motor operating points of one analysis: time- and energy-weighted distribution over a
speed x torque grid (paper Figs 12-13), the mean motor efficiency, and the efficiency map
under them, all from the analysed vehicle's motor model (the reports only draw these)."""

from dataclasses import dataclass

import numpy as np
import pandas as pd

from rigval.base.constants import RPM_PER_RAD_S

SPEED_STEP_RPM = 500.0
TORQUE_STEP_NM = 15.0
DEFAULT_MAX_SPEED_RPM = 9000.0  # paper Table 1
DEFAULT_MAX_TORQUE_NM = 255.0  # paper Table 1
MIN_POWER_W = 100.0  # samples below this shaft power (idle, coasting) carry no efficiency
MODEL_CELLS = (120, 100)  # (speed, torque) cells of a map drawn from the motor model
MAX_POINTS = 4000  # points kept per side for scatter views (decimated evenly in time)
SIDES = ("rig", "sim")
MODEL_SOURCE = "rigval.sims.motor"


@dataclass
class EfficiencyMap:
    """efficiency[i, j] at speed cell i, torque cell j (NaN where unknown or outside the
    torque envelope, None when there is no map); edges in rpm and N*m."""

    speed_edges_rpm: np.ndarray
    torque_edges_nm: np.ndarray
    efficiency: np.ndarray | None
    source: str


@dataclass
class OperatingPoints:
    """Grid edges and, per side ("rig"/"sim"), time (s) and energy (kWh of |shaft power|)
    per cell, shape (len(speed_edges)-1, len(torque_edges)-1), the summary figures, and the
    efficiency map to draw the points over."""

    speed_edges_rpm: np.ndarray
    torque_edges_nm: np.ndarray
    time_s: dict[str, np.ndarray]
    energy_kwh: dict[str, np.ndarray]
    summary: dict[str, dict]
    efficiency_map: EfficiencyMap


def default_edges(vehicle=None) -> tuple[np.ndarray, np.ndarray]:
    """500 rpm x 15 Nm cells covering the motor envelope (both torque quadrants)."""
    n_max = vehicle.motor.max_speed_rpm if vehicle is not None else DEFAULT_MAX_SPEED_RPM
    t_max = vehicle.motor.peak_torque_nm if vehicle is not None else DEFAULT_MAX_TORQUE_NM
    speed = np.arange(0.0, n_max + SPEED_STEP_RPM, SPEED_STEP_RPM)
    t_top = np.ceil(t_max / TORQUE_STEP_NM) * TORQUE_STEP_NM
    torque = np.arange(-t_top, t_top + TORQUE_STEP_NM / 2, TORQUE_STEP_NM)
    return speed, torque


def _centres(edges: np.ndarray) -> np.ndarray:
    return (edges[:-1] + edges[1:]) / 2


def model_efficiency(vehicle):
    """The simulator's motor efficiency model `f(speed_rpm, torque_nm)` of a vehicle (its
    measured map read once when the vehicle selects one)."""
    from rigval.sims import motor as sim_motor

    table = sim_motor.efficiency_map(vehicle.motor)
    return lambda n, t: sim_motor.efficiency(n, t, vehicle.motor, table)


def model_map(
    motor, efficiency_fn, speed_edges: np.ndarray, torque_edges: np.ndarray
) -> EfficiencyMap:
    """A motor's efficiency `efficiency_fn(speed, torque)` drawn MODEL_CELLS fine over the
    grid's extent, NaN outside the motor's torque envelope."""
    from rigval.sims import motor as sim_motor

    fine_speed = np.linspace(speed_edges[0], speed_edges[-1], MODEL_CELLS[0] + 1)
    fine_torque = np.linspace(torque_edges[0], torque_edges[-1], MODEL_CELLS[1] + 1)
    nn, tt = np.meshgrid(_centres(fine_speed), _centres(fine_torque), indexing="ij")
    eta = np.asarray(efficiency_fn(nn, tt), dtype=np.float64)
    inside = (tt <= sim_motor.max_torque_nm(nn, motor)) & (tt >= sim_motor.min_torque_nm(nn, motor))
    grid = np.where(inside & (eta > 0), eta, np.nan)
    return EfficiencyMap(fine_speed, fine_torque, grid, MODEL_SOURCE)


def recorded_map(
    aligned: pd.DataFrame, speed_edges: np.ndarray, torque_edges: np.ndarray
) -> EfficiencyMap:
    """Mean recorded motor_efficiency per cell (sim preferred: it covers the map smoothly);
    no map when neither side records one."""
    for side in ("sim", "rig"):
        col = f"{side}.motor_efficiency"
        points = side_points(aligned, side)
        if points is None or col not in aligned:
            continue
        n, q = points
        eta = aligned[col].to_numpy(dtype=np.float64)
        ok = np.isfinite(n) & np.isfinite(q) & np.isfinite(eta)
        count, _, _ = np.histogram2d(np.abs(n[ok]), q[ok], bins=(speed_edges, torque_edges))
        total, _, _ = np.histogram2d(
            np.abs(n[ok]), q[ok], bins=(speed_edges, torque_edges), weights=eta[ok]
        )
        with np.errstate(invalid="ignore", divide="ignore"):
            grid = np.where(count > 0, total / count, np.nan)
        return EfficiencyMap(speed_edges, torque_edges, grid, f"recorded {side} motor_efficiency")
    return EfficiencyMap(speed_edges, torque_edges, None, "none")


def drawn_map(op: OperatingPoints | None) -> EfficiencyMap:
    """The map the reports draw: the analysis' one, else a blank one on the default grid."""
    if op is not None:
        return op.efficiency_map
    return EfficiencyMap(*default_edges(), None, "none")


def side_points(aligned: pd.DataFrame, side: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(motor_speed_rpm, motor_torque_nm) of one side of an aligned frame, None without them."""
    sc, tc = f"{side}.motor_speed_rpm", f"{side}.motor_torque_nm"
    if sc not in aligned or tc not in aligned:
        return None
    return aligned[sc].to_numpy(dtype=np.float64), aligned[tc].to_numpy(dtype=np.float64)


def point_cloud(aligned: pd.DataFrame, side: str) -> np.ndarray:
    """(N, 2) [speed_rpm, torque_nm] of one side, finite rows, at most MAX_POINTS."""
    points = side_points(aligned, side)
    if points is None:
        return np.empty((0, 2))
    xy = np.column_stack(points)
    xy = xy[np.isfinite(xy).all(axis=1)]
    step = max(1, int(np.ceil(len(xy) / MAX_POINTS)))
    return xy[::step]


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


def operating_points(
    aligned: pd.DataFrame, vehicle=None, efficiency_fn=None
) -> OperatingPoints | None:
    """Distributions for the rig and sim traces of an aligned frame (rig./sim.motor_speed_rpm,
    .motor_torque_nm), None without either. Efficiency and map: the vehicle's motor model
    (`efficiency_fn(speed, torque)` overrides it), else the trace's own motor_efficiency."""
    speed_edges, torque_edges = default_edges(vehicle)
    if efficiency_fn is None and vehicle is not None:
        efficiency_fn = model_efficiency(vehicle)
    t = aligned["time_s"].to_numpy(dtype=float)
    times, energies, summaries = {}, {}, {}
    for side in SIDES:
        points = side_points(aligned, side)
        if points is None:
            continue
        n, q = points
        source = None
        if efficiency_fn is not None:
            eta = np.full_like(n, np.nan)
            ok = np.isfinite(n) & np.isfinite(q)
            eta[ok] = efficiency_fn(np.abs(n[ok]), q[ok])
            source = MODEL_SOURCE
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
    if vehicle is not None:
        emap = model_map(vehicle.motor, efficiency_fn, speed_edges, torque_edges)
    else:
        emap = recorded_map(aligned, speed_edges, torque_edges)
    return OperatingPoints(speed_edges, torque_edges, times, energies, summaries, emap)


def operating_points_section(ops: OperatingPoints | None, vehicle) -> dict | None:
    """The operating-point grid and per-side summaries (mean efficiency, motoring and
    generating energy) for report.json; the weights stay in AnalysisResult.operating_points."""
    if ops is None:
        return None
    return {
        "speed_edges_rpm": ops.speed_edges_rpm.tolist(),
        "torque_edges_nm": ops.torque_edges_nm.tolist(),
        "rig": ops.summary.get("rig"),
        "sim": ops.summary.get("sim"),
        "efficiency_source": MODEL_SOURCE if vehicle is not None else None,
    }
