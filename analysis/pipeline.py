"""The analysis pipeline: recording (+ simulation) -> aligned traces, metrics, report.json.

`analyze_recording` opens a recording; `analyze_frames` does the same work on DataFrames of
canonical signals (what a decoded recording and a simulator run give). The report layout is
documented in docs/report-schema.md.
"""

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

import rigval
from analysis.metrics import error_metrics, iso18571

SCHEMA_VERSION = 1
# Signal pairs rated rig vs sim (issue 6).
RATED_SIGNALS = (
    "vehicle_speed_kmh",
    "motor_speed_rpm",
    "motor_torque_nm",
    "dc_current_a",
    "dc_voltage_v",
    "dc_power_kw",
    "soc_pct",
)


@dataclass
class AnalysisResult:
    """Everything one analysis produced; `report` is the report.json content."""

    report: dict
    aligned: pd.DataFrame
    shifts: pd.DataFrame = field(default_factory=pd.DataFrame)
    operating_points: object | None = None
    warnings: list[str] = field(default_factory=list)


def signal_metrics(aligned: pd.DataFrame, warnings: list[str]) -> dict[str, dict]:
    """Error metrics and ISO/TS 18571 per rated signal present as rig.S and sim.S."""
    out: dict[str, dict] = {}
    t = aligned["time_s"].to_numpy()
    for name in RATED_SIGNALS:
        rig_col, sim_col = f"rig.{name}", f"sim.{name}"
        if rig_col not in aligned or sim_col not in aligned:
            side = "rig" if rig_col not in aligned else "simulation"
            warnings.append(f"{name}: not in the {side} trace, not rated")
            continue
        rig = aligned[rig_col].to_numpy(dtype=np.float64)
        sim = aligned[sim_col].to_numpy(dtype=np.float64)
        entry = error_metrics(rig, sim)
        keep = np.isfinite(rig) & np.isfinite(sim)
        try:
            # rate the finite samples as one raster (gaps are closed up, not interpolated)
            dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
            tt = np.arange(int(keep.sum())) * dt
            entry["iso18571"] = iso18571(tt, rig[keep], sim[keep]).to_dict()
        except ValueError as exc:
            entry["iso18571"] = None
            warnings.append(f"{name}: ISO/TS 18571 not rated ({exc})")
        out[name] = entry
    return out


def _json_safe(value):
    """NaN/inf -> None and numpy scalars -> Python, recursively, so json.dump writes valid JSON."""
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_json_safe(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_outputs(result: AnalysisResult, out_dir: str | Path) -> list[Path]:
    """Write report.json and aligned.parquet into out_dir; return the paths written.

    The single call site for outputs: report writers (rrd/html/md/junit) hook in here.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report_path = out / "report.json"
    report_path.write_text(json.dumps(_json_safe(result.report), indent=2) + "\n")
    aligned_path = out / "aligned.parquet"
    result.aligned.to_parquet(aligned_path, index=False)
    return [report_path, aligned_path]


def base_report() -> dict:
    """The report skeleton every analysis starts from."""
    return {"schema_version": SCHEMA_VERSION, "rigval_version": rigval.__version__}
