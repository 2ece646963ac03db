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
from rigval.sims.cycles import Cycle, load_cycle
from rigval.sims.gear_trace import commanded_gear
from rigval.sims.loop_layout import L_ENDED, OUT_TIME, SUMMARY_NAMES, start_state
from rigval.sims.loop_params import ChunkInputs, loop_tables, pack_params
from rigval.sims.shift_schedule import ShiftSchedule, resolve_schedule
from rigval.sims.soc_window import soc_window_range_km
from rigval.sims.step_loop import run_loop
from rigval.sims.vehicle import Vehicle, at_ambient, load_vehicle

# Steps whose inputs (target, feed-forward, grade) are prepared at a time: a range test of
# many repetitions (24 h at 10 ms: 8.6 M steps) then needs ~50 MB of inputs, not ~500 MB,
# and stops preparing them where its SOC floor ends the run.
CHUNK_STEPS = 1_000_000


@dataclass(frozen=True)
class SimRun:
    """One run's inputs, resolved and checked (`sim_run`): what the loop driver takes."""

    vehicle: Vehicle
    cycle: Cycle
    schedule: ShiftSchedule
    braking: ShiftSchedule | None  # decides the gear while braking; None: `schedule`
    dt_s: float
    stride: int  # steps per output row
    soc0_pct: float
    grade_pct: float | None  # a constant grade; None: the cycle's
    end_at_soc_floor: bool
    chunk: int  # steps whose inputs are prepared at a time, a whole number of rows


@dataclass
class SimResult:
    """A run's canonical trace (`frame`) and its summary figures (`summary`)."""

    frame: pd.DataFrame
    summary: dict


def check_step_s(value_s: float, name: str) -> None:
    """A time step or output interval: a number in (0, 1] s, else a RigvalError naming it."""
    if not (isinstance(value_s, int | float) and math.isfinite(value_s) and 0 < value_s <= 1.0):
        raise RigvalError(f"{name} must be a number in (0, 1] s, got {value_s!r}")


def simulate(vehicle: Vehicle | str | Path | None, cycle: Cycle | str | Path,
             schedule: ShiftSchedule | str | Path | None = None, dt_s: float = 0.01,
             output_dt_s: float | None = None, soc0_pct: float = 95.0,
             grade_pct: float | None = None,
             braking_schedule: ShiftSchedule | str | Path | None = None,
             end_at_soc_floor: bool = True, ambient_temp_c: float | None = None) -> SimResult:
    """Drive `cycle` with the PID driver; frame at the step rate (or every output_dt_s).

    `schedule` None: the vehicle's default (`default_schedule`: general; none for one gear).

    `braking_schedule` (e.g. "regen") decides the gear while braking; default: `schedule`.
    The run ends where the SOC reaches the pack's floor unless not `end_at_soc_floor` (a rig
    on a DC supply: the SOC then holds at the floor and the cycle runs to its end).
    `ambient_temp_c` soaks the car at that ambient (`at_ambient`); None: the vehicle file's.
    The frame is `iter_simulation`'s chunks joined.
    """
    *chunks, summary = _run(sim_run(vehicle, cycle, schedule, dt_s, output_dt_s, soc0_pct,
                                    grade_pct, braking_schedule, end_at_soc_floor, None,
                                    ambient_temp_c))
    frame = pd.concat(chunks, ignore_index=True) if len(chunks) > 1 else chunks[0]
    return SimResult(frame, summary)


def load_compiled() -> None:
    """Load the step loop's compiled code now (numba's set-up and cache, ~0.7 s) by a 1 s
    run of the default vehicle: a worker process forked to simulate pays it while its
    caller still reads the recording."""
    simulate(None, Cycle("load-compiled", np.array([0.0, 1.0]), np.array([0.0, 1.0])),
             dt_s=0.1)


def iter_simulation(vehicle: Vehicle | str | Path | None, cycle: Cycle | str | Path,
                    schedule: ShiftSchedule | str | Path | None = None, dt_s: float = 0.01,
                    output_dt_s: float | None = None, soc0_pct: float = 95.0,
                    grade_pct: float | None = None,
                    braking_schedule: ShiftSchedule | str | Path | None = None,
                    end_at_soc_floor: bool = True, chunk_steps: int | None = None,
                    ambient_temp_c: float | None = None) -> Iterator[pd.DataFrame | dict]:
    """`simulate`'s run as it goes: its frame chunk by chunk (`chunk_steps` steps each,
    default CHUNK_STEPS), then its summary dict; the chunks joined are `simulate`'s frame,
    bit for bit. The arguments are checked at the call (RigvalError), the steps run as the
    chunks are asked for."""
    return _run(sim_run(vehicle, cycle, schedule, dt_s, output_dt_s, soc0_pct, grade_pct,
                        braking_schedule, end_at_soc_floor, chunk_steps, ambient_temp_c))


def sim_run(vehicle: Vehicle | str | Path | None, cycle: Cycle | str | Path,
            schedule: ShiftSchedule | str | Path | None, dt_s: float, output_dt_s: float | None,
            soc0_pct: float, grade_pct: float | None,
            braking_schedule: ShiftSchedule | str | Path | None, end_at_soc_floor: bool,
            chunk_steps: int | None, ambient_temp_c: float | None = None) -> SimRun:
    """`iter_simulation`'s arguments resolved (names and files loaded) and checked, once."""
    if not isinstance(vehicle, Vehicle):
        vehicle = load_vehicle(vehicle)
    vehicle = at_ambient(vehicle, ambient_temp_c)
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
    return SimRun(vehicle, cycle, schedule, braking, dt_s, stride, soc0_pct, grade_pct,
                  end_at_soc_floor, chunk)


def _run(run: SimRun) -> Iterator[pd.DataFrame | dict]:
    """The one loop driver: inputs prepared `run.chunk` steps at a time (memory bounded by a
    chunk), the loop's state carried between them; yields each chunk's rows, then the
    summary."""
    vehicle, cycle, schedule, braking = run.vehicle, run.cycle, run.schedule, run.braking
    dt_s, stride, soc0_pct, chunk = run.dt_s, run.stride, run.soc0_pct, run.chunk
    n = int(round(cycle.duration_s / dt_s)) + 1  # the steps, t_0 .. t_(n - 1)
    preview_s = vehicle.driver.preview_s
    t0_s = float(cycle.time_s[0])
    prm = pack_params(vehicle, dt_s, soc0_pct, n, stride,
                      v0_mps=float(cycle.speed_at(np.array([t0_s]))[0]),
                      braking_schedule=braking is not None, end_at_soc_floor=run.end_at_soc_floor)
    tables = loop_tables(vehicle, schedule, braking)
    state, s = start_state(prm, prm.v0_mps)
    for k0 in range(0, n, chunk):
        t = t0_s + np.arange(k0, min(k0 + chunk + 1, n)) * dt_s  # + the next step's target
        v_tgt = cycle.speed_at(t)
        a_ff = (cycle.speed_at(t + preview_s) - v_tgt) / preview_s
        grade = cycle.grade_at(t) if run.grade_pct is None else np.full(t.shape, float(run.grade_pct))
        # the steps this chunk runs: `chunk`, or all that are left when the next chunk
        # would hold the last step only (the loop runs that step here, with its target)
        steps = n - k0 if n - k0 <= chunk + 1 else chunk
        rows = -(-steps // stride)
        out = np.zeros((rows, len(SIM_RESULT_COLUMNS)))
        inputs = ChunkInputs(k0, v_tgt, a_ff, np.arctan(grade / 100.0), commanded_gear(schedule, t))
        written = run_loop(prm, tables, inputs, out, state, s)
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
        "motor_temp_end_c": s["motor_temp_end"],
        "ambient_temp_c": vehicle.ambient_temp_c,
    }
