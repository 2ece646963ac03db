"""Dynamic (best-acceleration) shift schedule, paper sec 2 / Figs 1-2, for N gears.

For each throttle the up-shift speed of the pair (n, n+1) is where the acceleration curves
of eq (1) in both gears intersect (gear n accelerates harder before it, gear n+1 after);
the down-shift line follows eq (2). Points are found by a sign scan on a fine speed grid
and refined by bisection, all throttles at once, to the last bit of a double.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigval.base.constants import KMH_PER_MPS, RPM_PER_RAD_S
from rigval.base.errors import RigvalError
from rigval.sims import dynamics
from rigval.sims.motor import max_torque_nm
from rigval.sims.shift_schedule import (
    DOWNSHIFT_OFFSET_AN,
    ShiftSchedule,
    downshift_speed_kmh,
    make_line,
    register_schedule,
    validate,
)
from rigval.sims.vehicle import Vehicle

DEFAULT_THROTTLES = tuple(np.round(np.arange(0.1, 1.0001, 0.1), 6))  # paper: 10-100 %
SCAN_STEP_KMH = 0.25  # sign-scan resolution before bisection refines a bracket


@dataclass(frozen=True)
class Crossing:
    """One shift point of a sweep: where (speed) and at which throttles, or why none exists."""

    pair: int  # lower gear of the pair (1-based)
    key: float  # the swept quantity: throttle (dynamic) or output torque Nm (economic)
    speed_kmh: float | None
    throttle_low: float | None  # throttle in the lower gear at the point
    throttle_high: float | None  # throttle in the higher gear delivering the same output
    reason: str = ""  # why there is no point (empty when there is one)


def motor_speed_rpm(vehicle: Vehicle, gear: int, speed_kmh) -> np.ndarray:
    """Motor speed in `gear` (1-based) at vehicle speed(s) in km/h (rigval.sims.dynamics, in km/h)."""
    return dynamics.motor_speed_rpm(vehicle, np.asarray(speed_kmh, float) / KMH_PER_MPS, gear)


def gear_max_speed_kmh(vehicle: Vehicle, gear: int) -> float:
    """Vehicle speed at which `gear` reaches the motor's maximum speed."""
    i = vehicle.transmission.ratios[gear - 1]
    return vehicle.motor.max_speed_rpm / RPM_PER_RAD_S * vehicle.wheel_radius_m / i * KMH_PER_MPS


def wheel_force_n(vehicle: Vehicle, gear: int, speed_kmh, throttle) -> np.ndarray:
    """Tractive force at throttle alpha: alpha T_max(n) through the driveline (rigval.sims.dynamics)."""
    t = np.asarray(throttle, float) * max_torque_nm(motor_speed_rpm(vehicle, gear, speed_kmh),
                                                     vehicle.motor)
    return dynamics.tractive_force_n(vehicle, t, gear)


def acceleration_m_s2(vehicle: Vehicle, gear: int, speed_kmh, throttle) -> np.ndarray:
    """Eq (1) on a level road at throttle alpha in `gear` (rigval.sims.dynamics, speed in km/h)."""
    return dynamics.acceleration_m_s2(vehicle, np.asarray(speed_kmh, float) / KMH_PER_MPS,
                                      throttle, gear)


SIGN_CHANGE_BISECTIONS = 60  # halvings of a scan step: to the last bit of a double


def first_sign_changes(f, x: np.ndarray, values: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """Per row of `values` (curve k sampled on the scan grid x, NaN outside its range), the
    smallest x where it stops being > tol after having been > tol; NaN for none.

    `f(v)` evaluates every curve k at its own v[k]. All brackets are refined at once by
    bisection: to the zero for a strict sign change (below -tol at the bracket's end), else
    (a curve that only touches zero, equal curves beyond a point) to where f > tol ends.
    """
    pos = values > tol
    fall = pos[:, :-1] & ~pos[:, 1:] & ~np.isnan(values[:, 1:])
    j = np.argmax(fall, axis=1)
    a, b = x[j], x[j + 1]
    level = np.where(values[np.arange(len(j)), j + 1] < -tol, 0.0, tol)
    for _ in range(SIGN_CHANGE_BISECTIONS):
        m = 0.5 * (a + b)
        above = f(m) > level
        a, b = np.where(above, m, a), np.where(above, b, m)
    return np.where(fall.any(axis=1), b, np.nan)


def dynamic_crossings(vehicle: Vehicle, throttles=DEFAULT_THROTTLES) -> list[Crossing]:
    """Acceleration-curve intersections of every adjacent pair at every throttle (Fig 1)."""
    out = []
    alpha = np.asarray(throttles, float)
    for n in range(1, vehicle.transmission.n_gears):
        v_max = gear_max_speed_kmh(vehicle, n)

        def diff(v, a, n=n):
            return acceleration_m_s2(vehicle, n, v, a) - acceleration_m_s2(vehicle, n + 1, v, a)

        grid = np.arange(SCAN_STEP_KMH, v_max + SCAN_STEP_KMH / 2, SCAN_STEP_KMH)
        grid[-1] = min(grid[-1], v_max)
        speeds = first_sign_changes(lambda v: diff(v, alpha), grid,
                                    diff(grid[None, :], alpha[:, None]))
        for a, v in zip(alpha, speeds, strict=True):
            if np.isnan(v):
                out.append(Crossing(n, float(a), None, None, None,
                                    f"gear {n} accelerates at least as hard as gear {n + 1} up to "
                                    f"its maximum speed {v_max:.1f} km/h"))
            else:
                out.append(Crossing(n, float(a), float(v), float(a), float(a)))
    return out


def monotone_line_points(speeds, throttles) -> list[tuple[float, float]]:
    """Points ordered by speed; a speed decreasing with throttle keeps the order by speed."""
    pts = sorted(zip(speeds, throttles, strict=True))
    return [(float(v), float(a)) for v, a in pts]


def schedule_from_points(vehicle: Vehicle, name: str, kind: str, up_pts: list, down_pts: list,
                         notes: str, params: dict, check: bool = True) -> ShiftSchedule:
    """Assemble a schedule from per-pair point lists; validated unless check=False."""
    up = tuple(make_line(p, f"{name} pair {k + 1} up") for k, p in enumerate(up_pts))
    dn = tuple(make_line(p, f"{name} pair {k + 1} down") for k, p in enumerate(down_pts))
    s = ShiftSchedule(name, kind, up, dn, notes, params)
    if check:
        validate(s, vehicle.transmission.n_gears)
        check_speed_range(s, vehicle)
    return s


def check_speed_range(schedule: ShiftSchedule, vehicle: Vehicle) -> None:
    """Every shift point must be reachable: within the lower gear's motor speed range."""
    for k, (up, dn) in enumerate(zip(schedule.upshift, schedule.downshift, strict=True)):
        v_max = gear_max_speed_kmh(vehicle, k + 1)
        for tag, ln in (("up", up), ("down", dn)):
            if max(ln.speed_kmh) > v_max + 1e-6:
                raise RigvalError(
                    f"schedule {schedule.name!r}: gears {k + 1}-{k + 2} {tag}-shift line reaches "
                    f"{max(ln.speed_kmh):.1f} km/h, above gear {k + 1}'s motor limit "
                    f"{v_max:.1f} km/h"
                )


def dynamic_schedule(vehicle: Vehicle, throttles=DEFAULT_THROTTLES,
                     an: float = DOWNSHIFT_OFFSET_AN, form: str = "ratio") -> ShiftSchedule:
    """Up-shift line through the acceleration intersections, down-shift line from eq (2)."""
    crossings = dynamic_crossings(vehicle, throttles)
    ratios = vehicle.transmission.ratios
    up_pts, dn_pts = [], []
    for n in range(1, vehicle.transmission.n_gears):
        pts = [c for c in crossings if c.pair == n and c.speed_kmh is not None]
        if not pts:
            raise RigvalError(f"{vehicle.name}: no dynamic shift point for gears {n}-{n + 1} "
                              "at any throttle")
        v = np.array([c.speed_kmh for c in pts])
        a = [c.key for c in pts]
        v_dn = downshift_speed_kmh(v, ratios[n - 1], ratios[n], an, form)
        up_pts.append(monotone_line_points(v, a))
        dn_pts.append(monotone_line_points(v_dn, a))
    missing = [c for c in crossings if c.speed_kmh is None]
    notes = (f"acceleration-curve intersections at throttles {min(throttles):g}-{max(throttles):g}; "
             f"down-shift by eq (2) form {form!r}, A_n = {an}")
    if missing:
        notes += f"; {len(missing)} throttle(s) without intersection"
    params = {"throttles": [float(x) for x in throttles], "an": an, "form": form,
              "no_crossing": [{"pair": c.pair, "throttle": c.key, "reason": c.reason}
                              for c in missing]}
    return schedule_from_points(vehicle, "dynamic", "dynamic", up_pts, dn_pts, notes, params)


def _registered(vehicle: Vehicle) -> ShiftSchedule:
    return dynamic_schedule(vehicle)


register_schedule("dynamic", _registered)
