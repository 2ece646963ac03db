"""The analysis pipeline: recording (+ simulation) -> aligned traces, metrics, report.json.

`analyze_recording` opens a recording; `analyze_frames` does the same work on DataFrames of
canonical signals (what a decoded recording and a simulator run give). This module only
orchestrates; each job has its module: the session's inputs (session_inputs), the rig's
signals (rig_signals), the aligned frame (aligned_frame), SOC, energy and range
(energy_range), the signal ratings (signal_ratings), the repetitions (repetitions), drive
quality, shifts and operating points (their domain modules) and the report JSON
(report_json). The report layout is documented in docs/report-schema.md.
"""

from pathlib import Path

import numpy as np
import pandas as pd

from rigval.analysis import drive_quality, energy_range, segments, shift_events, soc
from rigval.analysis.aligned_frame import (  # noqa: F401  (public names kept importable here)
    ALIGN_SIGNALS,
    NEEDED_SIGNALS,
    Series,
    aligned_frame,
    rig_raster,
    up_to,
    with_sim,
)
from rigval.analysis.derived_signals import with_derived_signals
from rigval.analysis.energy_range import SOC_SOURCES  # noqa: F401
from rigval.analysis.operating_points import operating_points, operating_points_section
from rigval.analysis.raster import Raster
from rigval.analysis.repetitions import (
    find_repetitions,
    over_repetitions,
    segments_section,
    sim_covers,
)
from rigval.analysis.report_json import (  # noqa: F401
    SCHEMA_VERSION,
    AnalysisResult,
    base_report,
    json_safe,
    vehicle_entry,
    write_aligned,
    write_outputs,
    write_report_json,
)
from rigval.analysis.rig_signals import (  # noqa: F401
    AttachedFiles,
    RigSession,
    open_rig_session,
    read_rig_signals,
)
from rigval.analysis.session_inputs import (  # noqa: F401
    SessionInputs,
    SimSource,
    cycle_repeats,
    inputs_section,
    read_sim,
    resolve_inputs,
)
from rigval.analysis.signal_ratings import (  # noqa: F401
    ISO_SCORES,
    RATED_SIGNALS,
    signal_metrics,
    signals_section,
)
from rigval.base.errors import RigvalError
from rigval.base.forked_workers import ForkedWorker


def _compared(aligned: pd.DataFrame, has_sim: bool, inputs: SessionInputs, soc_trace,
              warnings: list[str]) -> tuple[dict, pd.DataFrame, object]:
    """The report's sections that compare rig and simulation or rate the rig on the cycle:
    signals, shifts, drive quality, repetitions and operating points."""
    segs = find_repetitions(aligned, inputs.repetition_template)
    slices = segments.segment_slices(aligned["time_s"].to_numpy(), segs)
    covered = sim_covers(aligned, segs, warnings)
    signals, rep_signals = signals_section(aligned, has_sim, slices, warnings, covered, segs)
    gears = shift_events.gear_events(aligned)
    shifts, shift_report = shift_events.shifts_section(aligned, has_sim, warnings, gears)
    drive = drive_quality.drive_quality_section(aligned, inputs.vehicle, warnings)
    ops = operating_points(aligned, inputs.vehicle)
    reps = segments_section(aligned, segs, slices, rep_signals, soc_trace, drive,
                            inputs.vehicle, covered, gears)
    section = {"signals": signals, "shifts": shift_report, **drive,
               "j2951_repetitions": over_repetitions(reps),
               "range_test": None,  # filled in last (after its warning, the last one)
               "segments": reps,
               "operating_points": operating_points_section(ops, inputs.vehicle)}
    return section, shifts, ops


def _not_applicable(aligned: pd.DataFrame, has_sim: bool, inputs: SessionInputs) -> dict:
    """What this session lacks for the criteria that compare it (need -> reason): a
    simulation, a target trace, gears to shift (reports/criteria.py judges them
    NOT_APPLICABLE)."""
    out = {}
    if not has_sim:
        out["simulation"] = ("no simulation" if inputs.cycle is not None
                             else "no simulation: the session names no cycle")
    if not np.isfinite(aligned["target_speed_kmh"].to_numpy(dtype=float)).any():
        out["target"] = "no target speed trace"
    if inputs.vehicle is not None and inputs.vehicle.transmission.n_gears < 2:
        out["gears"] = "one gear: nothing shifts"
    return out


def analyze_frames(
    rig: pd.DataFrame | Series | Raster,
    sim: pd.DataFrame | None = None,
    *,
    metadata: dict | None = None,
    vehicle=None,
    warnings: list[str] | None = None,
    report_extra: dict | None = None,
    cycle=None,
    inputs: SessionInputs | None = None,
) -> AnalysisResult:
    """The whole analysis on canonical signals: `rig` as a DataFrame with time_s (rig time
    base, s), name -> (time_s, values), or already on the raster (`read_rig_signals`);
    `sim` a simulator frame (SIM_RESULT_COLUMNS). The signals the rig lacks but can give
    are derived first (derived_signals). Every figure is computed up to the end of test
    (range_test.end_time_s). `inputs`: the session's, resolved once; default: the
    given `vehicle` (a Vehicle, or None) and `cycle` (a Cycle driven once; default: the
    cycle the metadata names)."""
    warnings = list(warnings or [])
    metadata = dict(metadata or {})
    if inputs is None:
        inputs = resolve_inputs(metadata, warnings, vehicle=vehicle, cycle=cycle,
                                default_vehicle=False)
    raster, derived = with_derived_signals(rig_raster(rig), inputs.vehicle)
    del rig  # a whole recording's raster is freed past the end of test (analyze_recording)
    if not raster.columns:
        raise RigvalError("the rig trace holds no canonical signal")
    missing = [s for s in RATED_SIGNALS if s not in raster.columns]
    if missing:
        warnings.append(f"recording lacks {', '.join(missing)}")
    recorded, sim_series, alignment = aligned_frame(raster, sim, warnings)
    del raster
    rating = soc.battery_rating(inputs.vehicle)
    traces, empty_s = energy_range.soc_traces(recorded, rating)  # counted once
    end = energy_range.find_test_end(recorded, traces, rating)
    measured_km = energy_range.measured_range_km(recorded, end)
    aligned = with_sim(up_to(recorded, end), sim_series)
    del recorded, sim_series  # the whole recording's raster, beyond the end of test
    soc_report, soc_trace = energy_range.soc_section(aligned, traces, empty_s, rating, warnings)
    distances = energy_range.distances_km(aligned, warnings)
    energy = energy_range.energy_section(aligned, distances)
    ranges = energy_range.range_section(soc_report, distances["rig"], energy, rating, warnings)
    compared, shifts, ops = _compared(aligned, sim is not None, inputs, soc_trace, warnings)

    report = base_report()
    report.update(report_extra or {})
    report.update(metadata=metadata, cycle=metadata.get("cycle"), schedule=metadata.get("schedule"))
    report["vehicle"] = vehicle_entry(inputs.vehicle, inputs.sources["vehicle"])
    if derived:
        report["signal_sources"] = {**(report.get("signal_sources") or {}), **derived}
    report.update(alignment)
    report.update(soc_report)
    report.update(distance_km=distances["rig"], range_km=ranges["range_km"], energy=energy)
    report.update(range_energy_km=ranges["range_energy_km"])
    report.update(compared)
    report["range_test"] = energy_range.range_test_section(measured_km, end, ranges, warnings)
    report["not_applicable"] = _not_applicable(aligned, sim is not None, inputs)
    report["warnings"] = warnings
    return AnalysisResult(report, aligned, shifts, ops, warnings)


def analyze_recording(
    path, sim: SimSource = "auto", vehicle: str | Path | None = None, *,
    allow_gaps: bool = False, skip_damaged: bool = False, signal_map=None, cycle=None,
    gear: str | None = None, worker: ForkedWorker | None = None,
) -> AnalysisResult:
    """Analyse one recording (a file, or a directory / the files of one rotated session)
    against a simulation ("auto": run the simulator on the cycle/schedule the recording
    carries or names; a parquet path; a DataFrame; or None); `vehicle` (a TOML file)
    replaces the recording's own; `skip_damaged`: analyse the intact rest of a damaged
    recording, gaps in the warnings; `signal_map` (a SignalMap) replaces the one attached;
    `cycle` (a Cycle, a shipped name, a CSV or "recorded") replaces the recording's cycle;
    `gear` "recorded": the simulation follows the recorded gear (session_inputs).
    `worker` (`report_workers(analysis=True).analysis`, its compiled code loaded while
    this process reads the recording) runs the simulation and the analysis of the frames."""
    warnings: list[str] = []
    raster, session, info = read_rig_signals(path, warnings, allow_gaps, skip_damaged,
                                             signal_map=signal_map, needed=NEEDED_SIGNALS)
    sources = info.pop("signal_sources")
    map_source = "override" if signal_map is not None else "attached" if info["signal_map"] else None
    inputs = resolve_inputs(session, warnings, attached=info.pop("attached_files"),
                            vehicle=vehicle, signal_map=(info["signal_map"], map_source),
                            cycle_required=isinstance(sim, str | Path) and str(sim) == "auto",
                            cycle=cycle, gear=gear, rig=raster)
    handed = [raster]
    del raster  # analyze_session holds the only reference: the raster is freed inside it
    if worker is None:
        return analyze_session(handed.pop(), sim, inputs, session, info, sources, warnings)
    worker.submit(__name__, "analyze_session", handed.pop(), sim, inputs, session, info,
                  sources, warnings)
    return worker.result()


def analyze_session(raster: Raster, sim: SimSource, inputs: SessionInputs, session: dict,
                    info: dict, sources: dict, warnings: list[str]) -> AnalysisResult:
    """`analyze_recording` past reading the recording (`info`: its file facts, `sources`:
    each signal's source): the simulation (`read_sim`) and `analyze_frames` on the rig's
    raster, with the session's resolved inputs."""
    sim_frame, source = read_sim(sim, inputs, warnings)
    handed = [raster]
    del raster  # analyze_frames holds the only reference: the raster is freed inside it
    return analyze_frames(
        handed.pop(),
        sim_frame,
        metadata=session,
        warnings=warnings,
        report_extra={"recording": info, "sim_source": source, "signal_sources": sources,
                      **inputs_section(inputs)},
        inputs=inputs,
    )
