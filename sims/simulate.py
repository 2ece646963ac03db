"""`simulate(vehicle, cycle, schedule)`: one forward-facing fixed-step run -> SimResult;
`iter_simulation`: the same run chunk by chunk (a long run's memory bounded by a chunk).

The per-step work is the numba loop in `rigval.sims.step_loop`; this module prepares its arrays
from the vehicle, cycle and schedule, and turns its output into the canonical DataFrame
(`rigval.base.signals.SIM_RESULT_COLUMNS`) and a summary dict.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from rigval.base.constants import KMH_PER_MPS
from rigval.base.errors import RigvalError
from rigval.base.signals import SIM_RESULT_COLUMNS
from rigval.sims import motor as motor_model
from rigval.sims.battery import forced_convection_w_m2_k
from rigval.sims.cycles import Cycle, load_cycle
from rigval.sims.shift_schedule import ShiftSchedule, resolve_schedule
from rigval.sims.soc_window import soc_window_range_km
from rigval.sims.step_loop import (
    L_ENDED,
    OUT_TIME,
    SUMMARY_NAMES,
    LoopParams,
    run_loop,
    start_state,
)
from rigval.sims.vehicle import Vehicle, load_vehicle

# Steps whose inputs (target, feed-forward, grade) are prepared at a time: a range test of
# many repetitions (24 h at 10 ms: 8.6 M steps) then needs ~50 MB of inputs, not ~500 MB,
# and stops preparing them where its SOC floor ends the run.
CHUNK_STEPS = 1_000_000


@dataclass
class SimResult:
    """A run's canonical trace (`frame`) and its summary figures (`summary`)."""

    frame: pd.DataFrame
    summary: dict


def pack_params(vehicle: Vehicle, dt_s: float, soc0_pct: float, v0_mps: float = 0.0,
                full_throttle: bool = False, stop_speed_mps: float = math.inf,
                braking_schedule: bool = False, end_at_soc_floor: bool = True) -> LoopParams:
    """The step loop's scalar parameters, each as the float or bool `LoopParams` declares."""
    rl, mo, tr, rg, ba, dr = (vehicle.road_load, vehicle.motor, vehicle.transmission,
                              vehicle.regen, vehicle.battery, vehicle.driver)
    th = ba.thermal
    values = {
        "dt_s": dt_s, "mass_kg": vehicle.mass_kg, "gravity_m_s2": rl.gravity_m_s2,
        "rolling_resistance": rl.rolling_resistance,
        "drag_area_half_rho_kg_m": 0.5 * rl.air_density_kg_m3 * rl.drag_coefficient * rl.frontal_area_m2,
        "wheel_radius_m": vehicle.wheel_radius_m, "driveline_efficiency": tr.efficiency,
        "peak_torque_nm": mo.peak_torque_nm, "peak_power_w": mo.peak_power_kw * 1e3,
        "max_speed_rpm": mo.max_speed_rpm, "generating_torque_scale": mo.generating_torque_scale,
        "inverter_efficiency": mo.inverter_efficiency,
        "motor_model_table": mo.efficiency.model == "table",
        "regen_max_power_w": rg.max_power_kw * 1e3, "regen_max_torque_fraction": rg.max_torque_fraction,
        "regen_brake_share": rg.brake_share,
        "regen_fade_start_mps": rg.fade_start_kmh / KMH_PER_MPS,
        "regen_fade_end_mps": rg.fade_end_kmh / KMH_PER_MPS,
        "brake_max_decel_m_s2": rg.brake_max_decel_m_s2, "shift_duration_s": tr.shift_duration_s,
        "min_shift_interval_s": tr.min_time_between_shifts_s,
        "torque_interruption": tr.torque_interruption,
        "kp_per_s": dr.kp_per_s, "ki_per_s2": dr.ki_per_s2, "kd": dr.kd,
        "integral_limit_m": dr.integral_limit_m,
        "cells_series": ba.cells_series, "cells_parallel": ba.cells_parallel,
        "capacity_ah": ba.capacity_ah, "soc_min_pct": ba.soc_min_pct, "soc_max_pct": ba.soc_max_pct,
        "charge_efficiency": ba.charge_coulombic_efficiency, "aux_power_w": ba.aux_power_w,
        "soc0_pct": soc0_pct, "cell_mass_kg": th.cell_mass_kg, "cell_cp_j_kg_k": th.cell_specific_heat_j_kg_k,
        "cell_area_m2": th.cell_cooling_area_m2, "ambient_c": th.ambient_temp_c,
        "temp0_c": th.initial_temp_c, "cooling_threshold_c": th.cooling_threshold_c,
        "h_free_w_m2_k": th.free_convection_w_m2_k,
        "h_forced_w_m2_k": forced_convection_w_m2_k(th),
        "full_throttle": full_throttle, "stop_speed_mps": stop_speed_mps, "v0_mps": v0_mps,
        "braking_schedule": braking_schedule, "end_at_soc_floor": end_at_soc_floor,
    }
    return LoopParams(**{name: kind(values[name])
                         for name, kind in LoopParams.__annotations__.items()})


def loop_arrays(vehicle: Vehicle, schedule: ShiftSchedule,
                braking: ShiftSchedule | None = None) -> tuple:
    """Vehicle/schedule tables for the loop: ratios .. battery tables, then shift lines
    (driving, then braking: the driving lines again when there is no braking schedule)."""
    mo, tr, ba = vehicle.motor, vehicle.transmission, vehicle.battery
    table = motor_model.efficiency_map(mo)
    if table is None:  # a 2x2 dummy keeps the loop signature fixed
        table = motor_model.MotorMap(np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.zeros((2, 2)))
    return (np.asarray(tr.ratios, float), np.asarray(tr.rotating_mass_factors, float),
            motor_model.parametric_coefficients(mo.efficiency),
            table.speed_rpm, table.torque_nm, np.ascontiguousarray(table.efficiency),
            np.asarray(ba.soc_table_fraction, float), np.asarray(ba.ocv_table_v, float),
            np.asarray(ba.r_discharge_table_ohm, float), np.asarray(ba.r_charge_table_ohm, float),
            *schedule.compiled(), *(braking or schedule).compiled())


def check_step_s(value_s: float, name: str) -> None:
    """A time step or output interval: a number in (0, 1] s, else a RigvalError naming it."""
    if not (isinstance(value_s, int | float) and math.isfinite(value_s) and 0 < value_s <= 1.0):
        raise RigvalError(f"{name} must be a number in (0, 1] s, got {value_s!r}")


def simulate(vehicle: Vehicle | str | Path | None, cycle: Cycle | str | Path,
             schedule: ShiftSchedule | str | Path = "general", dt_s: float = 0.01,
             output_dt_s: float | None = None, soc0_pct: float = 95.0,
             grade_pct: float | None = None,
             braking_schedule: ShiftSchedule | str | Path | None = None,
             end_at_soc_floor: bool = True) -> SimResult:
    """Drive `cycle` with the PID driver; frame at the step rate (or every output_dt_s).

    `braking_schedule` (e.g. "regen") decides the gear while braking; default: `schedule`.
    The run ends where the SOC reaches the pack's floor unless not `end_at_soc_floor` (a rig
    on a DC supply: the SOC then holds at the floor and the cycle runs to its end).
    The frame is `iter_simulation`'s chunks joined.
    """
    *chunks, summary = iter_simulation(vehicle, cycle, schedule, dt_s, output_dt_s, soc0_pct,
                                       grade_pct, braking_schedule, end_at_soc_floor)
    frame = pd.concat(chunks, ignore_index=True) if len(chunks) > 1 else chunks[0]
    return SimResult(frame, summary)


def iter_simulation(vehicle: Vehicle | str | Path | None, cycle: Cycle | str | Path,
                    schedule: ShiftSchedule | str | Path = "general", dt_s: float = 0.01,
                    output_dt_s: float | None = None, soc0_pct: float = 95.0,
                    grade_pct: float | None = None,
                    braking_schedule: ShiftSchedule | str | Path | None = None,
                    end_at_soc_floor: bool = True, chunk_steps: int | None = None
                    ) -> Iterator[pd.DataFrame | dict]:
    """`simulate`'s run as it goes: its frame chunk by chunk (`chunk_steps` steps each,
    default CHUNK_STEPS), then its summary dict; the chunks joined are `simulate`'s frame,
    bit for bit. The arguments are checked at the call (RigvalError), the steps run as the
    chunks are asked for."""
    if not isinstance(vehicle, Vehicle):
        vehicle = load_vehicle(vehicle)
    if not isinstance(cycle, Cycle):
        cycle = load_cycle(cycle)
    schedule = resolve_schedule(schedule, vehicle)
    braking = None if braking_schedule is None else resolve_schedule(braking_schedule, vehicle)
    check_step_s(dt_s, "dt_s")
    stride = 1
    if output_dt_s is not None:
        check_step_s(output_dt_s, "output_dt_s")
        stride = round(output_dt_s / dt_s)
        if stride < 1 or abs(stride * dt_s - output_dt_s) > 1e-9 * max(output_dt_s, 1.0):
            raise RigvalError(f"output_dt_s {output_dt_s} must be a whole multiple of dt_s {dt_s}")
    ba = vehicle.battery
    if not ba.soc_min_pct <= soc0_pct <= ba.soc_max_pct:
        raise RigvalError(f"soc0_pct {soc0_pct} outside {ba.soc_min_pct}..{ba.soc_max_pct} %")
    steps = CHUNK_STEPS if chunk_steps is None else int(chunk_steps)
    if steps < 1:
        raise RigvalError(f"chunk_steps must be >= 1, got {chunk_steps!r}")
    chunk = stride * max(steps // stride, 1)  # chunks start on output rows
    return _run(vehicle, cycle, schedule, braking, dt_s, stride, soc0_pct, grade_pct,
                end_at_soc_floor, chunk)


def _run(vehicle: Vehicle, cycle: Cycle, schedule: ShiftSchedule, braking: ShiftSchedule | None,
         dt_s: float, stride: int, soc0_pct: float, grade_pct: float | None,
         end_at_soc_floor: bool, chunk: int) -> Iterator[pd.DataFrame | dict]:
    """The one loop driver: inputs prepared `chunk` steps at a time (memory bounded by a
    chunk), the loop's state carried between them; yields each chunk's rows, then the
    summary."""
    n_steps = int(round(cycle.duration_s / dt_s))
    preview_s = vehicle.driver.preview_s
    t0_s = float(cycle.time_s[0])
    prm = pack_params(vehicle, dt_s, soc0_pct, v0_mps=float(cycle.speed_at(np.array([t0_s]))[0]),
                      braking_schedule=braking is not None, end_at_soc_floor=end_at_soc_floor)
    tables = loop_arrays(vehicle, schedule, braking)
    state, s = start_state(prm, prm.v0_mps)
    n = n_steps + 1
    for k0 in range(0, n, chunk):
        t = t0_s + np.arange(k0, min(k0 + chunk + 1, n)) * dt_s  # + the next step's target
        v_tgt = cycle.speed_at(t)
        a_ff = (cycle.speed_at(t + preview_s) - v_tgt) / preview_s
        grade = cycle.grade_at(t) if grade_pct is None else np.full(t.shape, float(grade_pct))
        # the steps this chunk runs: `chunk`, or all that are left when the next chunk
        # would hold the last step only (the loop runs that step here, with its target)
        steps = n - k0 if n - k0 <= chunk + 1 else chunk
        rows = -(-steps // stride)
        out = np.zeros((rows, len(SIM_RESULT_COLUMNS)))
        written = run_loop(prm, k0, n, v_tgt, a_ff, np.arctan(grade / 100.0), *tables, stride,
                           out, state, s)
        if written or k0 == 0:  # the first chunk even when empty: the frame's columns
            out = out[:written]
            out[:, OUT_TIME] += cycle.time_s[0]
            frame = pd.DataFrame(out, columns=list(SIM_RESULT_COLUMNS))
            frame["gear"] = frame["gear"].astype(np.int64)
            yield frame
        if state[L_ENDED]:
            break
    summary = _summary(vehicle, cycle, schedule, dict(zip(SUMMARY_NAMES, s, strict=True)),
                       soc0_pct, dt_s)
    summary["braking_schedule"] = braking.name if braking is not None else None
    yield summary


def _summary(vehicle: Vehicle, cycle: Cycle, schedule: ShiftSchedule, s: dict, soc0_pct: float,
             dt_s: float) -> dict:
    ba = vehicle.battery
    distance_km = s["distance_m"] / 1000.0
    energy_kwh = s["dc_energy_j"] / 3.6e6
    floor = not math.isnan(s["t_soc_floor_s"])
    return {
        "cycle": cycle.name,
        "schedule": schedule.name,
        "vehicle": vehicle.name,
        "dt_s": dt_s,
        "steps": int(s["steps"]),
        "duration_s": cycle.duration_s,
        "distance_km": distance_km,
        "target_distance_km": cycle.distance_km,
        "dc_energy_kwh": energy_kwh,
        "dc_discharge_kwh": s["dc_discharge_j"] / 3.6e6,
        "dc_charge_kwh": s["dc_charge_j"] / 3.6e6,
        "consumption_wh_per_km": energy_kwh * 1000.0 / distance_km if distance_km > 0 else None,
        "soc_start_pct": soc0_pct,
        "soc_end_pct": s["soc_end"],
        # at the floor the run ended: the range is the distance driven; else extrapolated
        "range_km": distance_km if floor else soc_window_range_km(
            distance_km, soc0_pct, s["soc_end"], (ba.soc_min_pct, ba.soc_max_pct)),
        "soc_floor_reached": floor,
        "soc_floor_time_s": cycle.time_s[0] + s["t_soc_floor_s"] if floor else None,
        "soc_floor_distance_km": distance_km if floor else None,
        "upshifts": int(s["upshifts"]),
        "downshifts": int(s["downshifts"]),
        "rmsse_kmh": math.sqrt(s["sq_err_sum"] / max(s["steps"], 1)) * KMH_PER_MPS,
        "max_speed_error_kmh": s["max_abs_err_mps"] * KMH_PER_MPS,
        "regen_wheel_kwh": s["regen_wheel_j"] / 3.6e6,
        "friction_brake_kwh": s["friction_brake_j"] / 3.6e6,
        "motor_loss_kwh": s["motor_loss_j"] / 3.6e6,
        "driveline_loss_kwh": s["driveline_loss_j"] / 3.6e6,
        "battery_temp_end_c": s["temp_end"],
    }
