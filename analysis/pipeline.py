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
from rigval.acquisition.recording_format import CYCLE_REPEATS_KEY
from rigval.analysis import (
    align,
    drive_quality,
    range_estimate,
    range_test,
    segments,
    shift_events,
    soc,
)
from rigval.analysis.metrics import error_metrics, grade, iso18571
from rigval.analysis.operating_points import MODEL_SOURCE, OperatingPoints, operating_points
from rigval.analysis.raster import Raster, raster_series
from rigval.analysis.rig_signals import (  # noqa: F401  (public names kept importable here)
    AttachedFiles,
    RigSession,
    open_rig_session,
    read_rig_signals,
)
from rigval.base.errors import RigvalError

SCHEMA_VERSION = 1
# Signal pairs rated rig vs sim.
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
    operating_points: OperatingPoints | None = None
    warnings: list[str] = field(default_factory=list)


def _iso18571_rating(t: np.ndarray, rig: np.ndarray, sim: np.ndarray) -> dict:
    """ISO/TS 18571 of the finite samples as one raster (gaps closed up, not interpolated)."""
    keep = np.isfinite(rig) & np.isfinite(sim)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    tt = np.arange(int(keep.sum())) * dt
    return iso18571(tt, rig[keep], sim[keep]).to_dict()


ISO_SCORES = ("corridor", "phase", "magnitude", "slope", "overall")


def _iso18571_mean(ratings: list[dict]) -> dict:
    """Mean of each ISO/TS 18571 score over the repetitions, graded by the mean overall."""
    mean = {k: float(np.mean([r[k] for r in ratings])) for k in ISO_SCORES}
    return {**mean, "grade": grade(mean["overall"])}


def signal_metrics(
    aligned: pd.DataFrame, warnings: list[str], slices: list[slice] | None = None
) -> tuple[dict[str, dict], list[dict[str, dict]]]:
    """Error metrics over the whole trace and ISO/TS 18571 per repetition (`slices`, default
    one: the whole trace) per rated signal present as rig.S and sim.S: the session's entries
    (`iso18571` the worst repetition's, `iso18571_mean` the mean) and each repetition's."""
    slices = slices or [slice(None)]
    out: dict[str, dict] = {}
    per_rep: list[dict[str, dict]] = [{} for _ in slices]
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
        ratings = []
        for k, sl in enumerate(slices):
            rep = error_metrics(rig[sl], sim[sl]) if len(slices) > 1 else dict(entry)
            try:
                rep["iso18571"] = _iso18571_rating(t[sl], rig[sl], sim[sl])
                ratings.append(rep["iso18571"])
            except ValueError as exc:
                rep["iso18571"] = None
                where = f" in repetition {k + 1}" if len(slices) > 1 else ""
                warnings.append(f"{name}: ISO/TS 18571 not rated{where} ({exc})")
            per_rep[k][name] = rep
        entry["iso18571"] = min(ratings, key=lambda r: r["overall"]) if ratings else None
        entry["iso18571_mean"] = _iso18571_mean(ratings) if ratings else None
        out[name] = entry
    return out, per_rep


def json_safe(value):
    """NaN/inf -> None and numpy scalars -> Python, recursively, so json.dump writes valid JSON."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return [json_safe(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_report_json(report: dict, out_dir: str | Path) -> Path:
    """Write out_dir/report.json (strict JSON: NaN -> null): the one writer of that file,
    for the analysis alone and for the reports' judged copy alike."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "report.json"
    path.write_text(json.dumps(json_safe(report), indent=2) + "\n", encoding="utf-8")
    return path


def write_aligned(result: AnalysisResult, out_dir: str | Path) -> Path:
    """Write out_dir/aligned.parquet, the aligned traces."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "aligned.parquet"
    result.aligned.to_parquet(path, index=False)
    return path


def write_outputs(result: AnalysisResult, out_dir: str | Path) -> list[Path]:
    """Write report.json and aligned.parquet of the analysis alone (no criteria, no
    verdict); return the paths. With reports, write_reports writes report.json instead."""
    return [write_report_json(result.report, out_dir), write_aligned(result, out_dir)]


def base_report() -> dict:
    """The report skeleton every analysis starts from."""
    return {"schema_version": SCHEMA_VERSION, "rigval_version": rigval.__version__}


Series = dict[str, tuple[np.ndarray, np.ndarray]]
SimSource = str | Path | pd.DataFrame | None


def _as_series(data: pd.DataFrame | Series) -> Series:
    return align.frame_series(data) if isinstance(data, pd.DataFrame) else dict(data)


def _rig_raster(rig: pd.DataFrame | Series | Raster) -> Raster:
    """The rig's canonical signals on the raster (time 0 at the first sample of any)."""
    if isinstance(rig, Raster):
        return rig
    series = _as_series(rig)
    return raster_series(((k, t, y) for k, (t, y) in series.items()),
                         {name: align.resample_kind(name) for name in series})


def _end_values(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    ok = np.isfinite(y)
    return (float(y[ok][0]), float(y[ok][-1])) if ok.any() else (math.nan, math.nan)


def _dc_power_kw(aligned: pd.DataFrame, side: str) -> np.ndarray | None:
    """DC power of one side on the raster: the signal, else V * I."""
    if f"{side}.dc_power_kw" in aligned:
        return aligned[f"{side}.dc_power_kw"].to_numpy(dtype=float)
    v, i = f"{side}.dc_voltage_v", f"{side}.dc_current_a"
    if v in aligned and i in aligned:
        return aligned[v].to_numpy(dtype=float) * aligned[i].to_numpy(dtype=float) / 1000.0
    return None


def _distance_trace_km(aligned: pd.DataFrame, side: str) -> np.ndarray | None:
    """Distance of one side from the trace's start, per sample: its distance_km signal (gaps
    bridged linearly), else the integral of its speed."""
    t = aligned["time_s"].to_numpy()
    col = f"{side}.distance_km"
    if col in aligned and np.isfinite(aligned[col]).sum() > 1:
        d = aligned[col].to_numpy(dtype=float)
        ok = np.isfinite(d)
        return np.interp(t, t[ok], d[ok]) - d[ok][0]
    col = f"{side}.vehicle_speed_kmh"
    if col in aligned and np.isfinite(aligned[col]).any():
        return soc.cumulative_integral(t, aligned[col].to_numpy(dtype=float)) / 3600.0
    return None


def _distance_km(aligned: pd.DataFrame, side: str) -> float | None:
    """Distance driven by one side over the whole frame."""
    d = _distance_trace_km(aligned, side)
    return float(d[-1]) if d is not None else None


def _road_load(vehicle) -> dict:
    """SAE J2951 road-load coefficients from the vehicle model: F0 = m g f, F2 = rho Cd A / 2."""
    rl = vehicle.road_load
    return {
        "f0_n": vehicle.mass_kg * rl.gravity_m_s2 * rl.rolling_resistance,
        "f1_n_per_mps": 0.0,
        "f2_n_per_mps2": 0.5 * rl.air_density_kg_m3 * rl.drag_coefficient * rl.frontal_area_m2,
        "etw_kg": vehicle.mass_kg,
    }


# Signals the clocks are aligned on, best first: the cycle target is one timeline on both
# clocks (free of driver and plant dynamics); vehicle and motor speed also carry those.
ALIGN_SIGNALS = ("target_speed_kmh", "vehicle_speed_kmh", "motor_speed_rpm")
# A recording must give one of these (alignment, distance and range rest on them).
NEEDED_SIGNALS = ("vehicle_speed_kmh", "motor_speed_rpm")


def _alignment(rig: Raster, sim: Series, warnings: list[str]) -> tuple[align.Alignment, str | None]:
    for name in ALIGN_SIGNALS:
        if name in rig.columns and name in sim and sim[name][0].size > 20:
            t, y = rig.series(name)
            if t.size <= 20:
                continue
            try:
                return align.estimate_alignment(t, y, *sim[name]), name
            except ValueError as exc:
                warnings.append(f"alignment on {name} failed ({exc})")
    warnings.append("no target, vehicle or motor speed on both sides: sim not time-aligned")
    return align.Alignment(0.0, 0.0, math.nan), None


def _recorded_frame(rig: Raster, sim_series: Series) -> pd.DataFrame:
    """The whole recording on the raster: time_s, the target speed (the rig's own, else
    the aligned simulation's) and the rig columns (sharing the raster's arrays)."""
    cols = {"time_s": rig.time_s}
    target = rig.columns.get("target_speed_kmh")
    if (target is None or not np.isfinite(target).any()) and "target_speed_kmh" in sim_series:
        target = align.resample_series({"target_speed_kmh": sim_series["target_speed_kmh"]},
                                       rig.time_s, max_gap_s=align.MAX_GAP_S)["target_speed_kmh"]
    cols["target_speed_kmh"] = (np.asarray(target, dtype=float) if target is not None
                                else np.full(rig.time_s.size, np.nan))
    cols |= {f"rig.{k}": v for k, v in rig.columns.items()}
    return pd.DataFrame(cols, copy=False)


def _aligned_frame(
    rig: Raster, sim: pd.DataFrame | None, warnings: list[str]
) -> tuple[pd.DataFrame, Series, dict]:
    """The recorded frame (`_recorded_frame`), the simulation aligned onto the rig clock
    (resampled later, up to the end of test: `_with_sim`), and the report's alignment keys."""
    sim_series: Series = {}
    alignment = align.Alignment(0.0, 0.0, math.nan)
    align_signal = None
    if sim is not None:
        sim_series = _as_series(sim)
        alignment, align_signal = _alignment(rig, sim_series, warnings)
        sim_series = {k: (alignment.sim_to_rig_time(t), y) for k, (t, y) in sim_series.items()}
    recorded = _recorded_frame(rig, sim_series)
    gaps = [g for key in rig.columns for g in rig.gaps.get(key, [])]

    grid = rig.time_s
    offset = alignment.time_offset_s if sim is not None else None
    drift = alignment.drift_ppm if sim is not None else None
    section = {
        "duration_s": float(grid[-1]) if grid.size else 0.0,
        "time_offset_s": offset,
        "drift_ppm": drift,
        "alignment": {
            "time_offset_s": offset,
            "drift_ppm": drift,
            "correlation": alignment.correlation if sim is not None else None,
            "signal": align_signal,
            "raster_dt_s": align.RASTER_DT_S,
            "max_gap_s": align.MAX_GAP_S,
            "gaps": gaps,
        },
    }
    if gaps:
        warnings.append(f"{len(gaps)} gap(s) in the rig signals: left as NaN, see alignment.gaps")
    return recorded, sim_series, section


def _with_sim(rig: pd.DataFrame, sim_series: Series) -> pd.DataFrame:
    """The rig frame (up to the end of test) with the aligned simulation resampled beside it."""
    grid = rig["time_s"].to_numpy()
    sim_cols = align.resample_series(sim_series, grid, prefix="sim.", max_gap_s=align.MAX_GAP_S)
    return pd.concat([rig, sim_cols], axis=1)


SOC_SOURCES = ("controller", "coulomb", "energy")  # the report's SOC: the first available


def _soc_traces(
    aligned: pd.DataFrame, rating: soc.BatteryRating, warnings: list[str] | None
) -> dict[str, np.ndarray]:
    """The rig's SOC by source: its controller's, and coulomb and energy counting from the
    controller's first SOC (else 95 %); a count below 0 % is floored there, with a warning."""
    t = aligned["time_s"].to_numpy()
    out: dict[str, np.ndarray] = {}
    soc0 = soc.SOC_INITIAL_PCT
    if "rig.soc_pct" in aligned and np.isfinite(aligned["rig.soc_pct"]).any():
        out["controller"] = aligned["rig.soc_pct"].to_numpy(dtype=float)
        soc0 = _end_values(t, out["controller"])[0]
    if "rig.dc_current_a" in aligned and np.isfinite(aligned["rig.dc_current_a"]).any():
        out["coulomb"] = soc.soc_from_current(
            t,
            aligned["rig.dc_current_a"].to_numpy(dtype=float),
            soc0_pct=soc0,
            capacity_ah=rating.capacity_ah,
        )
    power = _dc_power_kw(aligned, "rig")
    if power is not None and np.isfinite(power).any():
        out["energy"] = soc.soc_from_power(t, power, soc0_pct=soc0, energy_kwh=rating.energy_kwh)
    for source in ("coulomb", "energy"):
        if source in out:
            out[source], empty_s = soc.clipped_at_empty(t, out[source])
            if empty_s is not None and warnings is not None:
                warnings.append(
                    f"{source}-counted SOC falls below 0 % at {empty_s:.1f} s (capacity, energy "
                    "or current sign wrong?): floored at 0 %"
                )
    return out


def _soc_source(traces: dict[str, np.ndarray]) -> str | None:
    return next((s for s in SOC_SOURCES if s in traces), None)


def _soc_section(
    aligned: pd.DataFrame, rating: soc.BatteryRating, warnings: list[str]
) -> tuple[dict, np.ndarray | None]:
    """The rig's SOC by coulomb and energy counting and from its controller, and which of
    them the report's soc_start/end_pct take (controller, else coulomb, else energy); and
    that source's trace."""
    t = aligned["time_s"].to_numpy()
    traces = _soc_traces(aligned, rating, warnings)
    out: dict = {
        "initial_pct": soc.SOC_INITIAL_PCT,
        "window_pct": [rating.soc_min_pct, rating.soc_max_pct],
        "capacity_ah": rating.capacity_ah,
        "energy_kwh": rating.energy_kwh,
        "coulomb": None,
        "energy": None,
        "controller": None,
    }
    for source in ("coulomb", "energy"):
        if source in traces:
            y = traces[source]
            out[source] = {"start_pct": float(y[0]), "end_pct": float(y[-1])}
    if "controller" in traces:
        ctrl, coulomb = traces["controller"], traces.get("coulomb")
        a, b = _end_values(t, ctrl)
        diff = float(np.nanmax(np.abs(ctrl - coulomb))) if coulomb is not None else None
        out["controller"] = {"start_pct": a, "end_pct": b, "max_abs_diff_vs_coulomb_pct": diff}
    src = out["source"] = _soc_source(traces)
    if src is None:
        warnings.append(
            "no soc_pct, dc_current_a or dc_power_kw in the rig trace: no SOC, no range"
        )
    section = {
        "soc": out,
        "soc_source": src,
        "soc_start_pct": out[src]["start_pct"] if src else None,
        "soc_end_pct": out[src]["end_pct"] if src else None,
    }
    return section, traces.get(src) if src else None


def _distances_km(aligned: pd.DataFrame, warnings: list[str]) -> dict[str, float | None]:
    """Distance driven per side ("rig", "sim"); the rig's is the report's distance_km."""
    distances = {side: _distance_km(aligned, side) for side in ("rig", "sim")}
    if distances["rig"] is None:
        warnings.append(
            "no distance_km or vehicle_speed_kmh in the rig trace: no distance, no range"
        )
    return distances


def _energy_section(aligned: pd.DataFrame, distances: dict) -> dict:
    """DC energy and consumption per km of each side, and the simulation's difference."""
    t = aligned["time_s"].to_numpy()
    out: dict = {"rig": None, "sim": None, "difference_pct": None}
    for side in ("rig", "sim"):
        power = _dc_power_kw(aligned, side)
        if power is None or not np.isfinite(power).any():
            continue
        # over the side's own span: a simulation that ended at its SOC floor draws no more
        ok = np.flatnonzero(np.isfinite(power))
        span = slice(ok[0], ok[-1] + 1)
        e_kwh = soc.dc_energy_kwh(t[span], power[span])
        d = distances.get(side)
        out[side] = {
            "dc_energy_kwh": e_kwh,
            "wh_per_km": 1000.0 * e_kwh / d if d else None,
            "distance_km": d,
        }
    if out["rig"] and out["sim"] and out["rig"]["wh_per_km"] and out["sim"]["wh_per_km"]:
        r, m = out["rig"]["wh_per_km"], out["sim"]["wh_per_km"]
        out["difference_pct"] = 100.0 * (m - r) / r
    return out


def _range_section(
    soc_report: dict,
    distance_km: float | None,
    energy: dict,
    rating: soc.BatteryRating,
    warnings: list[str],
) -> dict:
    """Range by the paper's SOC extrapolation and from the DC energy per km (J1634 spirit)."""
    window = (rating.soc_min_pct, rating.soc_max_pct)
    out: dict = {"range_km": None, "range_energy_km": None}
    if soc_report["soc_source"] and distance_km:
        try:
            out["range_km"] = range_estimate.extrapolated_range_km(
                distance_km,
                soc_report["soc_start_pct"],
                soc_report["soc_end_pct"],
                soc_window_pct=window,
            )
        except ValueError as exc:
            warnings.append(f"range_km not computed: {exc}")
    if energy["rig"] and distance_km:
        try:
            out["range_energy_km"] = range_estimate.energy_range_km(
                energy["rig"]["dc_energy_kwh"],
                distance_km,
                range_estimate.usable_energy_kwh(rating.energy_kwh, soc_window_pct=window),
            )
        except ValueError as exc:
            warnings.append(f"range_energy_km not computed: {exc}")
    elif not energy["rig"]:
        warnings.append(
            "no dc_power_kw (or dc_voltage_v and dc_current_a) in the rig trace: no energy"
        )
    return out


def _signals_section(
    aligned: pd.DataFrame, has_sim: bool, slices: list[slice], warnings: list[str],
    covered: list[bool],
) -> tuple[dict, list[dict]]:
    """Rig-vs-simulation metrics per rated signal, for the session and per repetition the
    simulation covers (the others get none); empty without a simulation."""
    if not has_sim:
        warnings.append("no simulation: signals, shifts and alignment not compared")
        return {}, [{} for _ in slices]
    if all(covered):
        return signal_metrics(aligned, warnings, slices)
    rated = [sl for sl, ok in zip(slices, covered, strict=True) if ok]
    session, per_rep = signal_metrics(aligned, warnings, rated or None)
    reps = iter(per_rep if rated else [])
    return session, [next(reps) if ok else {} for ok in covered]


def _sim_covers(aligned: pd.DataFrame, segs: list[segments.Segment],
                warnings: list[str]) -> list[bool]:
    """Per repetition: does the simulation run to its end? (A range test's simulation ends
    at its own SOC floor, maybe before the rig's; a repetition past that is not compared.)"""
    speed = aligned.get("sim.vehicle_speed_kmh")
    if speed is None or len(segs) < 2:
        return [True] * len(segs)
    t = aligned["time_s"].to_numpy()
    finite = np.flatnonzero(np.isfinite(speed.to_numpy(dtype=float)))
    sim_end = float(t[finite[-1]]) if finite.size else -math.inf
    covered = [seg.end_s <= sim_end + 1.0 for seg in segs]  # within a raster step or so
    if not all(covered):
        first = covered.index(False) + 1
        warnings.append(f"the simulation ends at {sim_end:.1f} s (its SOC floor): repetitions "
                        f"{first}..{len(segs)} are not compared with it")
    return covered


def _shifts_section(
    aligned: pd.DataFrame, has_sim: bool, warnings: list[str]
) -> tuple[pd.DataFrame, dict | None]:
    """Rig and simulated shift events matched (table, report section); none without gears."""
    if "rig.gear" in aligned and "sim.gear" in aligned:
        return shift_events.shift_analysis(aligned)
    if has_sim:
        warnings.append("gear missing in the rig or sim trace: shifts not compared")
    return pd.DataFrame(columns=shift_events.MATCH_COLUMNS), None


def _speed_pair(aligned: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(time_s, target, rig speed) where both speeds are finite; None with 10 samples or fewer."""
    if "rig.vehicle_speed_kmh" not in aligned:
        return None
    target = aligned["target_speed_kmh"].to_numpy(dtype=float)
    v = aligned["rig.vehicle_speed_kmh"].to_numpy(dtype=float)
    ok = np.isfinite(v) & np.isfinite(target)
    if ok.sum() <= 10:
        return None
    return aligned["time_s"].to_numpy()[ok], target[ok], v[ok]


def _j2951(pair: tuple[np.ndarray, np.ndarray, np.ndarray], vehicle) -> dict:
    return drive_quality.j2951(*pair, **_road_load(vehicle)).to_dict()


def _drive_quality_section(aligned: pd.DataFrame, vehicle, warnings: list[str]) -> dict:
    """The rig's speed against the target: SAE J2951 (needs the vehicle's road load) and the
    speed-tolerance violations."""
    out: dict = {"j2951": None, "speed_violations": None}
    target = aligned["target_speed_kmh"].to_numpy(dtype=float)
    if not np.isfinite(target).any() or "rig.vehicle_speed_kmh" not in aligned:
        warnings.append("no target speed or rig vehicle speed: drive quality not rated")
        return out
    pair = _speed_pair(aligned)
    if pair is None:
        return out
    if vehicle is not None:
        out["j2951"] = _j2951(pair, vehicle)
    else:
        warnings.append("no vehicle model: SAE J2951 (needs road load) not computed")
    found = drive_quality.speed_tolerance_violations(*pair)
    out["speed_violations"] = {
        "count": len(found),
        "total_s": float(sum(x["duration_s"] for x in found)),
        "violations": found,
    }
    return out


def _operating_points_section(ops: OperatingPoints | None, vehicle) -> dict | None:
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


def cycle_repeats(metadata: dict) -> int:
    """How many times the session drove its cycle (`cycle_repeats`, default 1)."""
    value = metadata.get(CYCLE_REPEATS_KEY, "1")
    if not str(value).isdigit() or int(value) < 1:
        raise RigvalError(f"session metadata {CYCLE_REPEATS_KEY}={value!r} is not a whole "
                          "number >= 1")
    return int(value)


def _cycle_template(metadata: dict, warnings: list[str],
                    cycle=None) -> segments.CycleTemplate | None:
    """The template of `cycle` (a Cycle driven once), else of the cycle the metadata names
    (None: repetitions not looked for)."""
    if cycle is not None:
        return segments.cycle_template(cycle)
    name = metadata.get("cycle")
    if not name:
        return None
    try:
        from rigval.sims.cycles import load_cycle
    except ImportError:
        warnings.append("simulator not installed: cycle repetitions not looked for")
        return None
    try:
        return segments.cycle_template(load_cycle(name))
    except RigvalError as exc:
        warnings.append(f"cycle {name!r} not loaded ({exc}): repetitions not looked for")
        return None


def _find_segments(
    aligned: pd.DataFrame, metadata: dict, warnings: list[str], cycle=None
) -> list[segments.Segment]:
    """The session's cycle repetitions from its target trace; one (the whole trace, no
    phases) without a known cycle or a target."""
    t = aligned["time_s"].to_numpy()
    template = _cycle_template(metadata, warnings, cycle)
    target = aligned["target_speed_kmh"].to_numpy(dtype=float)
    if template is None or not np.isfinite(target).any():
        end = float(t[-1]) if t.size else 0.0
        return [segments.Segment(1, float(t[0]) if t.size else 0.0, end, 0.0, False)]
    return segments.find_segments(t, target, template)


def _span_figures(frame: pd.DataFrame, soc_trace: np.ndarray | None) -> dict:
    """Distance, energy per km of each side and SOC at start and end of one span."""
    distances = {side: _distance_km(frame, side) for side in ("rig", "sim")}
    t = frame["time_s"].to_numpy()
    soc_a, soc_b = _end_values(t, soc_trace) if soc_trace is not None else (None, None)
    return {
        "distance_km": distances["rig"],
        "energy": _energy_section(frame, distances),
        "soc_start_pct": soc_a,
        "soc_end_pct": soc_b,
    }


def _within(times: np.ndarray, seg: segments.Segment, last: bool) -> np.ndarray:
    """Events in [start_s, end_s) of a repetition ([start_s, end_s] for the last one)."""
    t = np.asarray(times, dtype=float)
    return (t >= seg.start_s) & ((t <= seg.end_s) if last else (t < seg.end_s))


def _end_temperatures(frame: pd.DataFrame) -> dict:
    out = {}
    for part in ("battery", "motor"):
        col = f"rig.{part}_temp_c"
        a, b = (
            _end_values(frame["time_s"].to_numpy(), frame[col].to_numpy(dtype=float))
            if col in frame
            else (None, None)
        )
        out |= {f"{part}_temp_start_c": a, f"{part}_temp_end_c": b}
    return out


def _segments_section(
    aligned: pd.DataFrame,
    segs: list[segments.Segment],
    slices: list[slice],
    rep_signals: list[dict],
    soc_trace: np.ndarray | None,
    drive: dict,
    vehicle,
    covered: list[bool],
) -> list[dict]:
    """One report entry per repetition (figures on its span, its phases'), see
    docs/report-schema.md; violations and gear shifts of the session counted where they start.
    A repetition the simulation does not cover (`covered`) has no simulation figures."""
    violations = (drive["speed_violations"] or {}).get("violations")
    t_all = aligned["time_s"].to_numpy()
    gear_events = {
        side: shift_events.detect_shifts(t_all, aligned[f"{side}.gear"].to_numpy())
        for side in ("rig", "sim")
        if f"{side}.gear" in aligned
    }
    out = []
    for k, (seg, sl) in enumerate(zip(segs, slices, strict=True)):
        last = k == len(segs) - 1
        frame = aligned.iloc[sl]
        trace = soc_trace[sl] if soc_trace is not None else None
        entry: dict = {
            "repetition": seg.repetition,
            "start_s": seg.start_s,
            "end_s": seg.end_s,
            "cycle_start_s": seg.cycle_start_s,
            "complete": seg.complete,
            "sim_complete": covered[k],
            **_span_figures(frame, trace),
            **_end_temperatures(frame),
        }
        if not covered[k]:
            entry["energy"] = {**entry["energy"], "sim": None, "difference_pct": None}
        pair = _speed_pair(frame)
        entry["j2951"] = _j2951(pair, vehicle) if pair is not None and vehicle is not None else None
        if violations is not None:
            mine = [v for v in violations if _within(np.array([v["start_s"]]), seg, last)[0]]
            entry["speed_violations"] = {
                "count": len(mine),
                "total_s": float(sum(v["duration_s"] for v in mine)),
            }
        else:
            entry["speed_violations"] = None
        entry["signals"] = rep_signals[k]
        counts = {}
        for side, events in gear_events.items():
            kinds = events["kind"].to_numpy()[_within(events["time_s"].to_numpy(), seg, last)]
            counts[side] = {"up": int((kinds == "up").sum()), "down": int((kinds == "down").sum())}
        entry["shifts"] = {"counts": counts}
        phases = []
        for name, a, b in seg.phases:
            t = frame["time_s"].to_numpy()
            psl = slice(int(np.searchsorted(t, a - 1e-9)), int(np.searchsorted(t, b + 1e-9)))
            ptrace = trace[psl] if trace is not None else None
            phases.append(
                {"name": name, "start_s": a, "end_s": b, **_span_figures(frame.iloc[psl], ptrace)}
            )
        entry["phases"] = phases
        out.append(entry)
    return out


def _over_repetitions(entries: list[dict]) -> dict | None:
    """Min, mean and max of each SAE J2951 rating over the repetitions rated."""
    rated = [e["j2951"] for e in entries if e["j2951"]]
    if not rated:
        return None
    keys = list(rated[0])
    values = {k: np.array([r[k] for r in rated], dtype=float) for k in keys}
    return {
        stat: {k: float(fn(v)) for k, v in values.items()}
        for stat, fn in (("min", np.min), ("mean", np.mean), ("max", np.max))
    }


def _test_end(aligned: pd.DataFrame, rating: soc.BatteryRating) -> range_test.EndOfTest:
    """Where the test ends on the whole recording: the report's SOC source reaching the
    vehicle's soc_min_pct, the rig losing the trace, else the last sample."""
    traces = _soc_traces(aligned, rating, None)
    src = _soc_source(traces)
    speed = aligned.get("rig.vehicle_speed_kmh")
    return range_test.end_of_test(
        aligned["time_s"].to_numpy(),
        traces[src] if src else None,
        rating.soc_min_pct,
        aligned["target_speed_kmh"].to_numpy(dtype=float),
        speed.to_numpy(dtype=float) if speed is not None else None,
    )


def _up_to(recorded: pd.DataFrame, end: range_test.EndOfTest) -> pd.DataFrame:
    """The recorded frame up to the end of test (a copy, so that the whole recording's
    raster can be freed; itself when the test ran to the end)."""
    if end.reason == "end_of_recording":
        return recorded
    t = recorded["time_s"].to_numpy()
    return recorded.iloc[: int(np.searchsorted(t, end.time_s + 1e-9))].copy()


def _measured_range_km(recorded: pd.DataFrame, end: range_test.EndOfTest) -> float | None:
    """The rig's distance to the end of test when it ended before the recording did."""
    if end.reason == "end_of_recording":
        return None
    d = _distance_trace_km(recorded, "rig")
    return float(np.interp(end.time_s, recorded["time_s"].to_numpy(), d)) if d is not None else None


def _range_test_section(
    measured_km: float | None, end: range_test.EndOfTest, ranges: dict, warnings: list[str]
) -> dict:
    """The end of test and the measured range (distance to it, when the test reached
    depletion) beside the extrapolated and energy ranges."""
    if end.reason != "end_of_recording":
        what = (
            "the rig SOC reached soc_min_pct"
            if end.reason == "soc_min"
            else f"the rig lost the trace ({end.violation['duration_s']:.1f} s below the band)"
        )
        warnings.append(f"test ended at {end.time_s:.1f} s: {what}; figures are up to there")
    return {
        "end_reason": end.reason,
        "end_time_s": end.time_s,
        "measured_range_km": measured_km,
        "extrapolated_range_km": ranges["range_km"],
        "energy_range_km": ranges["range_energy_km"],
        "end_violation": end.violation,
    }


def analyze_frames(
    rig: pd.DataFrame | Series,
    sim: pd.DataFrame | None = None,
    *,
    metadata: dict | None = None,
    vehicle=None,
    warnings: list[str] | None = None,
    report_extra: dict | None = None,
    cycle=None,
) -> AnalysisResult:
    """The whole analysis on canonical signals: `rig` as a DataFrame with time_s (rig time
    base, s), name -> (time_s, values), or already on the raster (`read_rig_signals`);
    `sim` a simulator frame (SIM_RESULT_COLUMNS).
    Every figure is computed up to the end of test (range_test.end_time_s). `cycle` (a
    Cycle driven once) finds the repetitions; default: the cycle the metadata names."""
    warnings = list(warnings or [])
    metadata = dict(metadata or {})
    raster = _rig_raster(rig)
    del rig  # a whole recording's raster is freed past the end of test (analyze_recording)
    if not raster.columns:
        raise RigvalError("the rig trace holds no canonical signal")
    has_sim = sim is not None
    recorded, sim_series, alignment = _aligned_frame(raster, sim, warnings)
    del raster
    rating = soc.battery_rating(vehicle)
    end = _test_end(recorded, rating)
    measured_km = _measured_range_km(recorded, end)
    aligned = _with_sim(_up_to(recorded, end), sim_series)
    del recorded, sim_series  # the whole recording's raster, beyond the end of test
    soc_report, soc_trace = _soc_section(aligned, rating, warnings)
    distances = _distances_km(aligned, warnings)
    energy = _energy_section(aligned, distances)
    ranges = _range_section(soc_report, distances["rig"], energy, rating, warnings)
    segs = _find_segments(aligned, metadata, warnings, cycle)
    slices = segments.segment_slices(aligned["time_s"].to_numpy(), segs)
    covered = _sim_covers(aligned, segs, warnings)
    signals, rep_signals = _signals_section(aligned, has_sim, slices, warnings, covered)
    shifts, shift_report = _shifts_section(aligned, has_sim, warnings)
    drive = _drive_quality_section(aligned, vehicle, warnings)
    ops = operating_points(aligned, vehicle)
    reps = _segments_section(aligned, segs, slices, rep_signals, soc_trace, drive, vehicle,
                             covered)
    range_report = _range_test_section(measured_km, end, ranges, warnings)

    report = base_report()
    report.update(report_extra or {})
    report.update(metadata=metadata, cycle=metadata.get("cycle"), schedule=metadata.get("schedule"))
    report.update(alignment)
    report.update(soc_report)
    report.update(distance_km=distances["rig"], range_km=ranges["range_km"], energy=energy)
    report.update(range_energy_km=ranges["range_energy_km"], signals=signals, shifts=shift_report)
    report.update(drive)
    report["j2951_repetitions"] = _over_repetitions(reps)
    report["range_test"] = range_report
    report["segments"] = reps
    report["operating_points"] = _operating_points_section(ops, vehicle)
    report["warnings"] = warnings
    return AnalysisResult(report, aligned, shifts, ops, warnings)


def _load_vehicle(vehicle, metadata: dict, warnings: list[str], attached: AttachedFiles):
    """The vehicle model: the given file, else the attached one, else the file the metadata
    names, else the shipped one (None without sims)."""
    try:
        from rigval.sims.vehicle import load_vehicle
    except ImportError:
        warnings.append("simulator not installed: vehicle defaults from the paper")
        return None
    if vehicle is not None:
        return load_vehicle(vehicle)
    if "vehicle" in attached:
        name, text = attached["vehicle"]
        return load_vehicle(name, text, attached.get("motor_map", ("", None))[1])
    named = metadata.get("vehicle")
    if named and Path(named).is_file():
        return load_vehicle(named)
    v = load_vehicle(None)
    if named and named != v.name:
        warnings.append(f"recording names vehicle {named!r}: not a file, using {v.name!r}")
    return v


def _simulate(metadata: dict, vehicle, warnings: list[str], attached: AttachedFiles,
              once=None) -> pd.DataFrame | None:
    """Run the simulator on the cycle and schedule the recording carries (attached files
    first, so any machine gets the same result; `once`: the attached cycle, loaded), else
    those its metadata names."""
    cycle = metadata.get("cycle")
    if not cycle:
        warnings.append("recording metadata names no cycle: --sim auto skipped, no simulation")
        return None
    schedule = metadata.get("schedule") or "general"
    if not metadata.get("schedule"):
        warnings.append("recording metadata names no schedule: simulating with 'general'")
    from rigval.sims.cycles import load_cycle
    from rigval.sims.shift_schedule import load_schedule
    from rigval.sims.simulate import simulate

    once = once if once is not None else load_cycle(cycle)
    cycle = once.repeated(cycle_repeats(metadata))  # a range test: as often as the rig drove it
    if "schedule" in attached:
        schedule = load_schedule(*attached["schedule"])

    soc0 = float(metadata.get("soc0_pct", soc.SOC_INITIAL_PCT))
    return simulate(vehicle, cycle, schedule, dt_s=0.01, output_dt_s=0.1, soc0_pct=soc0).frame


def _read_sim(sim: SimSource, metadata: dict, vehicle, warnings: list[str],
              attached: AttachedFiles, once=None):
    if sim is None:
        return None, None
    if isinstance(sim, pd.DataFrame):
        return sim, "dataframe"
    if str(sim) == "auto":
        return _simulate(metadata, vehicle, warnings, attached, once), "auto"
    path = Path(sim)
    if not path.is_file():
        raise RigvalError(f"simulation file not found: {path}")
    try:
        frame = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several types for a non-parquet file
        raise RigvalError(f"{path}: not a parquet simulation result ({exc})") from None
    if "time_s" not in frame:
        raise RigvalError(f"{path}: simulation result has no time_s column")
    return frame, f"file:{path}"


def analyze_recording(
    path, sim: SimSource = "auto", vehicle: str | Path | None = None, *,
    allow_gaps: bool = False, skip_damaged: bool = False, signal_map=None,
) -> AnalysisResult:
    """Analyse one recording (a file, or a directory / the files of one rotated session)
    against a simulation ("auto": run the simulator on the cycle/schedule the recording
    carries or names; a parquet path; a DataFrame; or None); `vehicle` (a TOML file)
    replaces the recording's own; `skip_damaged`: analyse the intact rest of a damaged
    recording, gaps in the warnings; `signal_map` (a SignalMap) replaces the one attached."""
    warnings: list[str] = []
    raster, session, info = read_rig_signals(path, warnings, allow_gaps, skip_damaged,
                                             signal_map=signal_map, needed=NEEDED_SIGNALS)
    sources = info.pop("signal_sources")
    missing = [s for s in RATED_SIGNALS if s not in raster.columns]
    if missing:
        warnings.append(f"recording lacks {', '.join(missing)}")
    attached = info.pop("attached_files")
    once = None
    if "cycle" in attached:  # the attached user cycle: simulated, and the repetitions' template
        from rigval.sims.cycles import read_cycle_csv

        once = read_cycle_csv(*attached["cycle"])
    veh = _load_vehicle(vehicle, session, warnings, attached)
    sim_frame, source = _read_sim(sim, session, veh, warnings, attached, once)
    handed = [raster]
    del raster  # analyze_frames holds the only reference: the raster is freed inside it
    return analyze_frames(
        handed.pop(),
        sim_frame,
        metadata=session,
        vehicle=veh,
        warnings=warnings,
        report_extra={"recording": info, "sim_source": source, "signal_sources": sources},
        cycle=once,
    )
