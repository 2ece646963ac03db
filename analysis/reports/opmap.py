"""Motor operating points and the efficiency map under them, for the rrd and HTML views.

The map comes from the analysis' OperatingPoints when it carries an efficiency grid, else
from the simulator's motor model (rigval.sims.motor, the shipped vehicle unless `vehicle` is given)
masked to its torque envelope, else from the binned mean of a recorded motor_efficiency.
"""

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .panels import SOURCES

# Default grid when the analysis gives none: bins of 250 rpm and 10 N*m.
_DEFAULT_BIN_RPM, _DEFAULT_BIN_NM = 250.0, 10.0
# Cells (speed, torque) of a map drawn from the simulator's model.
MODEL_CELLS = (120, 100)
# Points kept per source for scatter views (decimated evenly in time).
MAX_POINTS = 4000


@dataclass
class EfficiencyMap:
    """efficiency[i, j] at speed bin i, torque bin j (NaN where unknown); edges in rpm and N*m."""

    speed_edges_rpm: np.ndarray
    torque_edges_nm: np.ndarray
    efficiency: np.ndarray | None
    source: str


def operating_points(aligned: pd.DataFrame, source: str) -> np.ndarray:
    """(N, 2) [motor_speed_rpm, motor_torque_nm] of `source`, finite rows, at most MAX_POINTS."""
    cols = [f"{source}.motor_speed_rpm", f"{source}.motor_torque_nm"]
    if not all(c in aligned for c in cols):
        return np.empty((0, 2))
    xy = aligned[cols].to_numpy(dtype=np.float64)
    xy = xy[np.isfinite(xy).all(axis=1)]
    step = max(1, int(np.ceil(len(xy) / MAX_POINTS)))
    return xy[::step]


def _edges(op: object, name: str) -> np.ndarray | None:
    value = op.get(name) if isinstance(op, dict) else getattr(op, name, None)
    if value is None:
        return None
    arr = np.asarray(value, dtype=np.float64)
    return arr if arr.ndim == 1 and arr.size >= 2 else None


def efficiency_map(
    aligned: pd.DataFrame, op: object = None, vehicle: object = None
) -> EfficiencyMap:
    """The map to draw under the operating points (see the module docstring)."""
    speed_edges = _edges(op, "speed_edges_rpm") if op is not None else None
    torque_edges = _edges(op, "torque_edges_nm") if op is not None else None
    if speed_edges is None or torque_edges is None:
        speed_edges, torque_edges = _default_edges(aligned)
    shape = (speed_edges.size - 1, torque_edges.size - 1)
    if op is not None:
        for name in ("efficiency", "efficiency_map"):
            grid = op.get(name) if isinstance(op, dict) else getattr(op, name, None)
            if grid is not None and np.shape(grid) == shape:
                return EfficiencyMap(
                    speed_edges, torque_edges, np.asarray(grid, np.float64), "motor map"
                )
    # a model can be drawn finer than the analysis' grid, over the same extent
    fine_speed = np.linspace(speed_edges[0], speed_edges[-1], MODEL_CELLS[0] + 1)
    fine_torque = np.linspace(torque_edges[0], torque_edges[-1], MODEL_CELLS[1] + 1)
    model = _model_efficiency(fine_speed, fine_torque, vehicle)
    if model is not None:
        return EfficiencyMap(fine_speed, fine_torque, model, "rigval.sims.motor")
    return EfficiencyMap(
        speed_edges, torque_edges, *_binned_efficiency(aligned, speed_edges, torque_edges)
    )


def _model_efficiency(
    speed_edges: np.ndarray, torque_edges: np.ndarray, vehicle: object
) -> np.ndarray | None:
    """The simulator's efficiency at the cell centres, NaN outside the motor's torque envelope."""
    try:
        from rigval.sims import motor as sim_motor
        from rigval.sims.vehicle import load_vehicle

        motor = (vehicle if vehicle is not None else load_vehicle()).motor
        n = (speed_edges[:-1] + speed_edges[1:]) / 2
        t = (torque_edges[:-1] + torque_edges[1:]) / 2
        nn, tt = np.meshgrid(n, t, indexing="ij")
        eta = np.asarray(sim_motor.efficiency(nn, tt, motor), dtype=np.float64)
        inside = (tt <= sim_motor.max_torque_nm(nn, motor)) & (
            tt >= sim_motor.min_torque_nm(nn, motor)
        )
    except Exception:  # no simulator or vehicle: fall back to the recorded efficiency
        return None
    return np.where(inside & (eta > 0), eta, np.nan)


def _default_edges(aligned: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    pts = np.vstack([operating_points(aligned, s) for s in SOURCES] + [np.zeros((1, 2))])
    rpm_max = max(_DEFAULT_BIN_RPM, float(np.max(pts[:, 0])))
    nm_max = max(_DEFAULT_BIN_NM, float(np.max(np.abs(pts[:, 1]))))
    speed = np.arange(0.0, rpm_max + _DEFAULT_BIN_RPM, _DEFAULT_BIN_RPM)
    half = np.arange(0.0, nm_max + _DEFAULT_BIN_NM, _DEFAULT_BIN_NM)
    return speed, np.concatenate([-half[:0:-1], half])


def _binned_efficiency(
    aligned: pd.DataFrame, speed_edges: np.ndarray, torque_edges: np.ndarray
) -> tuple[np.ndarray | None, str]:
    """Mean recorded motor_efficiency per bin (sim preferred: it covers the map smoothly)."""
    for src in ("sim", "rig"):
        cols = [f"{src}.motor_speed_rpm", f"{src}.motor_torque_nm", f"{src}.motor_efficiency"]
        if not all(c in aligned for c in cols):
            continue
        x, y, eta = (aligned[c].to_numpy(dtype=np.float64) for c in cols)
        ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(eta)
        total, _, _ = np.histogram2d(
            x[ok], y[ok], bins=(speed_edges, torque_edges), weights=eta[ok]
        )
        count, _, _ = np.histogram2d(x[ok], y[ok], bins=(speed_edges, torque_edges))
        with np.errstate(invalid="ignore", divide="ignore"):
            grid = np.where(count > 0, total / count, np.nan)
        return grid, f"recorded {src} motor_efficiency"
    return None, "none"
