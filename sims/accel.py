"""Full-throttle acceleration test (paper sec 5: 0-100 km/h) with a chosen shift schedule."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rigval.base.constants import KMH_PER_MPS
from rigval.base.errors import RigvalError
from rigval.base.signals import SIM_RESULT_COLUMNS
from rigval.sims.loop_layout import OUT_GEAR, OUT_SPEED, SUMMARY_NAMES, start_state
from rigval.sims.loop_params import ChunkInputs, loop_tables, pack_params
from rigval.sims.shift_schedule import ShiftSchedule, resolve_schedule
from rigval.sims.simulate import check_step_s
from rigval.sims.step_loop import run_loop
from rigval.sims.vehicle import Vehicle, load_vehicle

MAX_TEST_S = 120.0  # give up if the car has not reached the end speed by then


def accel_time_s(vehicle: Vehicle | str | Path | None = None,
                 schedule: ShiftSchedule | str | Path | None = None, end_kmh: float = 100.0,
                 dt_s: float = 0.01, soc0_pct: float = 95.0) -> dict:
    """Seconds from standstill to end_kmh at full throttle; also shifts and the up-shift speed.
    `schedule` None: the vehicle's default (general; none for one gear)."""
    if not isinstance(vehicle, Vehicle):
        vehicle = load_vehicle(vehicle)
    schedule = resolve_schedule(schedule, vehicle)
    if not (0 < end_kmh < 400):
        raise RigvalError(f"end speed {end_kmh} km/h out of range")
    check_step_s(dt_s, "dt_s")
    n = int(round(MAX_TEST_S / dt_s)) + 1
    prm = pack_params(vehicle, dt_s, soc0_pct, n, full_throttle=True,
                      stop_speed_mps=end_kmh / KMH_PER_MPS)
    zeros = np.zeros(n)
    out = np.zeros((n, len(SIM_RESULT_COLUMNS)))
    state, s = start_state(prm, 0.0)
    rows = run_loop(prm, loop_tables(vehicle, schedule), ChunkInputs(0, zeros, zeros, zeros), out,
                    state, s)
    summary = dict(zip(SUMMARY_NAMES, s, strict=True))
    t = summary["t_stop_s"]
    if not math.isfinite(t):
        raise RigvalError(f"{vehicle.name} does not reach {end_kmh:g} km/h within {MAX_TEST_S:g} s")
    gear = out[:rows, OUT_GEAR]
    first_up = np.flatnonzero(np.diff(gear) > 0)
    return {
        "t_0_100_s" if end_kmh == 100.0 else f"t_0_{end_kmh:g}_s": t,
        "schedule": schedule.name,
        "vehicle": vehicle.name,
        "end_speed_kmh": end_kmh,
        "upshifts": int(summary["upshifts"]),
        "first_upshift_done_kmh": float(out[first_up[0] + 1, OUT_SPEED]) if first_up.size else None,
        "distance_m": summary["distance_m"],
    }
