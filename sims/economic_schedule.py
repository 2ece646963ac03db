"""Economic (best motor efficiency) shift schedule, paper sec 3 / Figs 3-6, for N gears.

Along a constant transmission-output torque T0 the motor runs at T0 / (i_n eta_T) and
v i_n / r in gear n. Where its efficiency in gear n falls below that in gear n+1 (point A,
Fig 4) is the shift point; the throttles there in both gears (a and a', Fig 5) give the
raw up- and down-shift points. Fig 6 moves the down-shift line away by eq (2). Torques
where the two efficiency curves do not cross inside the region both gears can deliver are
reported with the reason, never filled in.
"""

from __future__ import annotations

import numpy as np

from rigval.base.errors import RigvalError
from rigval.sims.dynamic_schedule import (
    SCAN_STEP_KMH,
    Crossing,
    first_sign_changes,
    gear_max_speed_kmh,
    monotone_line_points,
    motor_speed_rpm,
    schedule_from_points,
)
from rigval.sims.motor import efficiency, efficiency_map, max_torque_nm, min_torque_nm
from rigval.sims.shift_schedule import (
    DOWNSHIFT_OFFSET_AN,
    ShiftSchedule,
    downshift_speed_kmh,
    register_schedule,
)
from rigval.sims.vehicle import Vehicle

DEFAULT_TORQUE_STEPS = 37  # T0 sweep: this many torques (2.5 % steps of the overlap limit) ...
DEFAULT_MIN_TORQUE_FRACTION = 0.10  # ... from 10 % of it (as the dynamic sweep's 10 % throttle)
EQUAL_EFFICIENCY_TOL = 1e-9  # efficiency differences below this count as "equal"
DOWN_BASES = ("upshift", "crossing")
# Eq (2) form for the Fig 6 adjustment: MODEL-NOTES' alternative (1 - A_n) v_up. The default
# ratio form leaves only 3-5 km/h at 30-40 km/h, and the car hunts at the ECE gear-change
# holds (14 up-shifts on one NEDC instead of the rig's 9, measured); "simple" gives 9.
ECONOMIC_DOWNSHIFT_FORM = "simple"


def motor_torque_nm(vehicle: Vehicle, gear: int, output_torque_nm) -> np.ndarray:
    """Motor torque delivering T0 at the transmission output (through eta_T when motoring)."""
    tr = vehicle.transmission
    t0 = np.asarray(output_torque_nm, float)
    i = tr.ratios[gear - 1]
    return np.where(t0 >= 0, t0 / (i * tr.efficiency), t0 * tr.efficiency / i)


def gear_efficiency(vehicle: Vehicle, gear: int, speed_kmh, output_torque_nm, table=None):
    """Motor efficiency in `gear` along output torque T0; NaN where the gear cannot deliver."""
    n = motor_speed_rpm(vehicle, gear, speed_kmh)
    t = motor_torque_nm(vehicle, gear, output_torque_nm) + 0 * n
    eta = efficiency(n, t, vehicle.motor, table)
    t_max = max_torque_nm(n, vehicle.motor)
    t_min = min_torque_nm(n, vehicle.motor)
    ok = (n <= vehicle.motor.max_speed_rpm) & (t <= t_max + 1e-9) & (t >= t_min - 1e-9)
    return np.where(ok, eta, np.nan)


def gear_throttle(vehicle: Vehicle, gear: int, speed_kmh, output_torque_nm) -> np.ndarray:
    """Throttle (motoring) or regen fraction (generating) of the envelope in `gear` for T0."""
    n = motor_speed_rpm(vehicle, gear, speed_kmh)
    t = motor_torque_nm(vehicle, gear, output_torque_nm)
    env = np.where(t >= 0, max_torque_nm(n, vehicle.motor), -min_torque_nm(n, vehicle.motor))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.abs(t) / env


def pair_torque_limit_nm(vehicle: Vehicle, pair: int, generating: bool = False) -> float:
    """Largest |T0| both gears of the pair can deliver at some common speed (the overlap)."""
    v = np.linspace(SCAN_STEP_KMH, gear_max_speed_kmh(vehicle, pair), 2000)
    tr, mo = vehicle.transmission, vehicle.motor
    lims = []
    for g in (pair, pair + 1):
        n = motor_speed_rpm(vehicle, g, v)
        env = -min_torque_nm(n, mo) if generating else max_torque_nm(n, mo)
        eta = 1.0 / tr.efficiency if generating else tr.efficiency
        lims.append(env * tr.ratios[g - 1] * eta)
    return float(np.max(np.minimum(*lims)))


def pair_crossings(vehicle: Vehicle, pair: int, t0_nm, table=None) -> list[Crossing]:
    """Points A of Fig 4 for every output torque of `t0_nm` (negative = generating), or the
    reason for none: one scan of all torques on the speed grid, one vectorised refinement."""
    v_max = gear_max_speed_kmh(vehicle, pair)
    t0 = np.asarray(t0_nm, float).reshape(-1)

    def raw_diff(v, t):
        return (gear_efficiency(vehicle, pair, v, t, table)
                - gear_efficiency(vehicle, pair + 1, v, t, table))

    grid = np.arange(SCAN_STEP_KMH, v_max + SCAN_STEP_KMH / 2, SCAN_STEP_KMH)
    diff_grid = raw_diff(grid[None, :], t0[:, None])
    speeds = first_sign_changes(lambda v: np.nan_to_num(raw_diff(v, t0)), grid, diff_grid,
                                tol=EQUAL_EFFICIENCY_TOL)
    a = gear_throttle(vehicle, pair, np.nan_to_num(speeds), t0)
    a2 = gear_throttle(vehicle, pair + 1, np.nan_to_num(speeds), t0)
    out = []
    for k, t in enumerate(t0.tolist()):
        both = ~np.isnan(diff_grid[k])
        d = diff_grid[k][both]
        if not both.any():
            reason = "the two gears cannot deliver this torque at a common speed"
        elif np.all(np.abs(d) <= EQUAL_EFFICIENCY_TOL):
            reason = "equal efficiency in both gears (no crossing)"
        elif np.isnan(speeds[k]):
            lo, hi = grid[both][0], grid[both][-1]
            better = pair if np.mean(d) > 0 else pair + 1
            reason = (f"gear {better} is at least as efficient over the whole common range "
                      f"{lo:.1f}-{hi:.1f} km/h (no crossing)")
        else:
            out.append(Crossing(pair, t, float(speeds[k]), float(a[k]), float(a2[k])))
            continue
        out.append(Crossing(pair, t, None, None, None, reason))
    return out


def economic_crossing(vehicle: Vehicle, pair: int, t0_nm: float, table=None) -> Crossing:
    """Point A of Fig 4 for one output torque (negative = generating), or the reason for none."""
    return pair_crossings(vehicle, pair, [t0_nm], table)[0]


def torque_sweep_nm(vehicle: Vehicle, pair: int, steps: int = DEFAULT_TORQUE_STEPS,
                    generating: bool = False,
                    min_fraction: float = DEFAULT_MIN_TORQUE_FRACTION) -> np.ndarray:
    """`steps` output torques from min_fraction of the pair's overlap limit up to the limit."""
    t_lim = pair_torque_limit_nm(vehicle, pair, generating)
    t = np.linspace(min_fraction * t_lim, t_lim, steps)
    return -t if generating else t


def economic_crossings(vehicle: Vehicle, steps: int = DEFAULT_TORQUE_STEPS,
                       generating: bool = False,
                       min_fraction: float = DEFAULT_MIN_TORQUE_FRACTION) -> list[Crossing]:
    """Every pair's points A over its torque sweep (motoring, or generating when asked)."""
    table = efficiency_map(vehicle.motor)
    return [c for n in range(1, vehicle.transmission.n_gears)
            for c in pair_crossings(vehicle, n, torque_sweep_nm(vehicle, n, steps, generating,
                                                                min_fraction), table)]


def economic_schedule(vehicle: Vehicle, steps: int = DEFAULT_TORQUE_STEPS, adjusted: bool = True,
                      an: float = DOWNSHIFT_OFFSET_AN, form: str = ECONOMIC_DOWNSHIFT_FORM,
                      down_base: str = "crossing",
                      min_fraction: float = DEFAULT_MIN_TORQUE_FRACTION,
                      generating: bool = False) -> ShiftSchedule:
    """Fig 5 (adjusted=False: down points at a') or Fig 6 (eq 2 applied to the `down_base`:
    "crossing" = the a' points in the higher gear's throttle, "upshift" = the a points).

    generating=True: the braking schedule (paper sec 7 future work) from the generating
    quadrant; its "throttle" is the regen torque as a fraction of the generating envelope.
    """
    if down_base not in DOWN_BASES:
        raise RigvalError(f"down_base {down_base!r}: choose {' or '.join(DOWN_BASES)}")
    crossings = economic_crossings(vehicle, steps, generating, min_fraction)
    ratios = vehicle.transmission.ratios
    up_pts, dn_pts = [], []
    for n in range(1, vehicle.transmission.n_gears):
        pts = [c for c in crossings if c.pair == n and c.speed_kmh is not None]
        if not pts:
            reasons = sorted({c.reason for c in crossings if c.pair == n})
            raise RigvalError(f"{vehicle.name}: no economic shift point for gears {n}-{n + 1}: "
                              + "; ".join(reasons))
        v = np.array([c.speed_kmh for c in pts])
        a = np.array([c.throttle_low for c in pts])
        a2 = np.array([c.throttle_high for c in pts])
        up_pts.append(monotone_line_points(v, a))
        if not adjusted:
            dn_pts.append(monotone_line_points(v, a2))
        else:
            v_dn = downshift_speed_kmh(v, ratios[n - 1], ratios[n], an, form)
            dn_pts.append(monotone_line_points(v_dn, a if down_base == "upshift" else a2))
    missing = [c for c in crossings if c.speed_kmh is None]
    kind = ("regen" if generating else "economic") + ("" if adjusted else "-raw")
    quadrant = "generating (braking)" if generating else "motoring"
    notes = (f"{quadrant} motor-efficiency crossings along {steps} output torques per pair; "
             + (f"down-shift by eq (2) form {form!r}, A_n = {an}, from the {down_base} points"
                if adjusted else "down-shift points at a' (Fig 5, unadjusted)"))
    if missing:
        notes += f"; {len(missing)} torque(s) without crossing (see params.no_crossing)"
    params = {"torque_steps": steps, "min_torque_fraction": min_fraction, "adjusted": adjusted, "an": an, "form": form,
              "down_base": down_base, "generating": generating,
              "no_crossing": [{"pair": c.pair, "output_torque_nm": c.key, "reason": c.reason}
                              for c in missing]}
    if not adjusted:
        notes += "; Fig 5 only, not for driving: the lines touch where both gears run at constant power"
    return schedule_from_points(vehicle, kind, kind, up_pts, dn_pts, notes, params, check=adjusted)


def _registered(vehicle: Vehicle) -> ShiftSchedule:
    return economic_schedule(vehicle)


register_schedule("economic", _registered)
