"""A realistic stand-in for rigval.analysis.pipeline.AnalysisResult: the fields the reports read."""

from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np
import pandas as pd

from rigval.analysis.operating_points import EfficiencyMap

RATIOS = (10.0, 5.5)  # overall ratio per gear (two-speed)
WHEEL_RADIUS_M = 0.30


@dataclass
class FakeResult:
    report: dict[str, Any]
    aligned: pd.DataFrame
    shifts: pd.DataFrame
    operating_points: Any
    warnings: list[str] = field(default_factory=list)


def _target_kmh(t_s: np.ndarray) -> np.ndarray:
    """An ECE-15-like trapezoid repeated: 0 -> 50 km/h -> 0 every 100 s."""
    phase = t_s % 100.0
    return np.interp(phase, [0, 10, 30, 60, 80, 100], [0, 0, 50, 50, 0, 0])


def _mcdonald_efficiency(edges_rpm: np.ndarray, edges_nm: np.ndarray) -> np.ndarray:
    """McDonald's loss model at the bin centres (MODEL-NOTES: C0..C3 for this motor), (n_speed, n_torque)."""
    w = (edges_rpm[:-1] + edges_rpm[1:]) / 2 * 2 * np.pi / 60
    tq = np.abs((edges_nm[:-1] + edges_nm[1:]) / 2)
    w, tq = np.meshgrid(w, tq, indexing="ij")
    loss = 138.9 + 0.4421 * w + 4.645e-6 * w**3 + 0.1157 * tq**2
    return w * tq / (w * tq + loss)


def make_result(
    duration_s: float = 300.0,
    rate_hz: float = 10.0,
    seed: int = 0,
    rmsse_kmh: float = 0.6,
    session: str = "nedc-economic",
) -> FakeResult:
    """A fake analysis of a `duration_s` test: rig and sim traces, shifts at 30 km/h."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    target = _target_kmh(t)
    sim_v = np.clip(target + 0.2 * np.sin(t / 7.0), 0, None)
    rig_v = np.clip(target + rng.normal(0, 0.4, t.size), 0, None)
    frame: dict[str, np.ndarray] = {"time_s": t, "target_speed_kmh": target}
    for src, v in (("rig", rig_v), ("sim", sim_v)):
        gear = np.where(v > 30.0, 2, 1)
        ratio = np.where(gear == 2, RATIOS[1], RATIOS[0])
        rpm = v / 3.6 / WHEEL_RADIUS_M * ratio * 60 / (2 * np.pi)
        accel = np.gradient(v / 3.6, t)
        torque = (1500 * accel + 150 + 0.4 * v**2 / 12.96) * WHEEL_RADIUS_M / ratio
        if src == "rig":
            torque = torque * 1.08
        power_kw = rpm * 2 * np.pi / 60 * torque / 1000 / 0.9
        volt = np.full_like(t, 380.0) if src == "rig" else 360 - 0.05 * power_kw
        current = power_kw * 1000 / volt
        soc = 95.0 - np.cumsum(current) / rate_hz / (3600 * 66) * 100
        frame.update(
            {
                f"{src}.vehicle_speed_kmh": v,
                f"{src}.motor_speed_rpm": rpm,
                f"{src}.motor_torque_nm": torque,
                f"{src}.dc_voltage_v": volt,
                f"{src}.dc_current_a": current,
                f"{src}.dc_power_kw": power_kw,
                f"{src}.soc_pct": soc,
                f"{src}.gear": gear,
            }
        )
    aligned = pd.DataFrame(frame)
    up = np.flatnonzero(np.diff(aligned["rig.gear"].to_numpy()) != 0) + 1
    shifts = pd.DataFrame(
        {
            "kind": np.where(aligned["rig.gear"].to_numpy()[up] == 2, "up", "down"),
            "from_gear": np.where(aligned["rig.gear"].to_numpy()[up] == 2, 1, 2),
            "to_gear": aligned["rig.gear"].to_numpy()[up],
            "rig_time_s": t[up],
            "sim_time_s": t[up] - 0.1,
            "offset_s": np.full(up.size, 0.1),
            "rig_speed_kmh": rig_v[up],
            "sim_speed_kmh": sim_v[up],
        }
    )
    signals = {}
    for name, grade in (
        ("vehicle_speed_kmh", "excellent"),
        ("motor_speed_rpm", "good"),
        ("motor_torque_nm", "fair"),
        ("dc_power_kw", "fair"),
        ("soc_pct", "good"),
    ):
        err = aligned[f"rig.{name}"] - aligned[f"sim.{name}"]
        signals[name] = {
            "rmse": float(np.sqrt(np.mean(err**2))),
            "nrmse": 0.05,
            "mae": float(np.mean(np.abs(err))),
            "max_abs_error": float(np.max(np.abs(err))),
            "bias": float(np.mean(err)),
            "pearson_r": 0.98,
            "r2": 0.95,
            "iso18571": {
                "corridor": 0.9,
                "phase": 0.95,
                "magnitude": 0.85,
                "slope": 0.8,
                "overall": {"excellent": 0.96, "good": 0.85, "fair": 0.7}[grade],
                "grade": grade,
            },
        }
    dist_km = float(np.sum(rig_v) / rate_hz / 3600)
    soc_end = float(aligned["rig.soc_pct"].iloc[-1])
    rig_range = dist_km * 85 / (95 - soc_end)
    report = {
        "soc_start_pct": 95.0,
        "soc_end_pct": soc_end,
        "distance_km": dist_km,
        "range_km": rig_range,
        "range_energy_km": rig_range * 0.97,
        "time_offset_s": 0.12,
        "drift_ppm": 3.5,
        "signals": signals,
        "energy": {
            "rig": {"dc_energy_kwh": 0.55, "wh_per_km": 110.0, "distance_km": dist_km},
            "sim": {"dc_energy_kwh": 0.52, "wh_per_km": 104.0, "distance_km": dist_km},
            "difference_pct": -5.45,
        },
        "shifts": {
            "counts": {
                "rig": {
                    "up": int(np.sum(shifts.kind == "up")),
                    "down": int(np.sum(shifts.kind == "down")),
                },
                "sim": {
                    "up": int(np.sum(shifts.kind == "up")),
                    "down": int(np.sum(shifts.kind == "down")),
                },
            },
            "matches": int(len(shifts)),
            "gear_agreement_pct": 97.5,
        },
        "j2951": {
            "er_pct": 1.2,
            "dr_pct": 0.3,
            "eer_pct": 0.9,
            "ascr_pct": 4.0,
            "iwr_pct": 1.5,
            "rmsse_kmh": rmsse_kmh,
        },
        "speed_violations": {
            "count": 1,
            "total_s": 2.4,
            "violations": [
                {
                    "start_s": 120.1,
                    "end_s": 122.5,
                    "duration_s": 2.4,
                    "side": "above",
                    "max_excess_kmh": 1.1,
                }
            ],
        },
        "operating_points": {
            "speed_edges_rpm": [],
            "torque_edges_nm": [],
            "efficiency_source": None,
        },
        "schema_version": 1,
        "recording": {"path": f"{session}.mcap", "frames": 1000, "truncated": False},
        "metadata": {"cycle": "NEDC", "schedule": "economic", "rig": "virtual"},
        "cycle": "NEDC",
        "schedule": "economic",
        "duration_s": float(duration_s),
        "warnings": ["fake: generated by tests"],
    }
    edges_rpm = np.linspace(0, 10000, 41)
    edges_nm = np.linspace(-300, 300, 41)
    ops = SimpleNamespace(
        speed_edges_rpm=edges_rpm,
        torque_edges_nm=edges_nm,
        efficiency_map=EfficiencyMap(
            edges_rpm, edges_nm, _mcdonald_efficiency(edges_rpm, edges_nm), "motor map"
        ),
    )
    return FakeResult(report, aligned, shifts, ops, list(report["warnings"]))
