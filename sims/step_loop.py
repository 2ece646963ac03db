"""The compiled forward-facing step loop: driver -> TCU -> motor -> driveline -> car -> battery.

One explicit-Euler step per dt. Scalar parameters travel in one `LoopParams` named tuple
(built by `rigval.sims.simulate.pack_params`); tables travel as arrays. Row k of the output
holds the state at t_k and the commands applied over [t_k, t_k + dt). The output and summary
column indices are looked up by name in their lists, so adding a column cannot desynchronise
them. Table lookups stay in `run_loop`: every array handed to a helper costs reference-count
updates per call, which made the loop 2.4x slower (measured); the helpers take scalars.
"""

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from rigval.base.constants import RPM_PER_RAD_S
from rigval.base.signals import SIM_RESULT_COLUMNS
from rigval.sims.battery import cell_temp_step_c, current_from_power_scalar, soc_step_pct
from rigval.sims.motor import bilinear_scalar, max_torque_scalar, parametric_loss_w
from rigval.sims.shift_schedule import decide_scalar


class LoopParams(NamedTuple):
    """The loop's scalar parameters (SI unless the name says), built by `pack_params`."""

    dt_s: float
    mass_kg: float
    gravity_m_s2: float
    rolling_resistance: float
    drag_area_half_rho_kg_m: float  # 1/2 rho C_D A
    wheel_radius_m: float
    driveline_efficiency: float
    peak_torque_nm: float
    peak_power_w: float
    max_speed_rpm: float
    generating_torque_scale: float
    inverter_efficiency: float
    motor_model_table: bool  # the measured map, else the parametric model
    regen_max_power_w: float
    regen_max_torque_fraction: float
    regen_brake_share: float
    regen_fade_start_mps: float
    regen_fade_end_mps: float
    brake_max_decel_m_s2: float
    shift_duration_s: float
    min_shift_interval_s: float
    torque_interruption: bool
    kp_per_s: float
    ki_per_s2: float
    kd: float
    integral_limit_m: float
    cells_series: float
    cells_parallel: float
    capacity_ah: float
    soc_min_pct: float
    soc_max_pct: float
    charge_efficiency: float
    aux_power_w: float
    soc0_pct: float
    cell_mass_kg: float
    cell_cp_j_kg_k: float
    cell_area_m2: float
    ambient_c: float
    temp0_c: float
    cooling_threshold_c: float
    h_free_w_m2_k: float
    h_forced_w_m2_k: float
    full_throttle: bool  # the 0-100 test: pedal down, stop at stop_speed_mps
    stop_speed_mps: float
    v0_mps: float
    braking_schedule: bool  # the b* lines decide the gear while braking
    end_at_soc_floor: bool  # the run ends where the SOC reaches soc_min_pct


OUT_TIME = SIM_RESULT_COLUMNS.index("time_s")
OUT_TARGET_SPEED = SIM_RESULT_COLUMNS.index("target_speed_kmh")
OUT_SPEED = SIM_RESULT_COLUMNS.index("vehicle_speed_kmh")
OUT_ACCEL_PEDAL = SIM_RESULT_COLUMNS.index("accel_pedal_pct")
OUT_BRAKE_PEDAL = SIM_RESULT_COLUMNS.index("brake_pedal_pct")
OUT_GEAR = SIM_RESULT_COLUMNS.index("gear")
OUT_MOTOR_SPEED = SIM_RESULT_COLUMNS.index("motor_speed_rpm")
OUT_MOTOR_TORQUE = SIM_RESULT_COLUMNS.index("motor_torque_nm")
OUT_MOTOR_EFFICIENCY = SIM_RESULT_COLUMNS.index("motor_efficiency")
OUT_DC_VOLTAGE = SIM_RESULT_COLUMNS.index("dc_voltage_v")
OUT_DC_CURRENT = SIM_RESULT_COLUMNS.index("dc_current_a")
OUT_DC_POWER = SIM_RESULT_COLUMNS.index("dc_power_kw")
OUT_SOC = SIM_RESULT_COLUMNS.index("soc_pct")
OUT_BATTERY_TEMP = SIM_RESULT_COLUMNS.index("battery_temp_c")
OUT_DISTANCE = SIM_RESULT_COLUMNS.index("distance_km")

SUMMARY_NAMES = (
    "steps", "distance_m", "dc_energy_j", "dc_discharge_j", "dc_charge_j", "regen_wheel_j",
    "friction_brake_j", "sq_err_sum", "max_abs_err_mps", "upshifts", "downshifts", "soc_end",
    "temp_end", "t_stop_s", "motor_loss_j", "driveline_loss_j", "t_soc_floor_s",
)
S_STEPS = SUMMARY_NAMES.index("steps")
S_DISTANCE = SUMMARY_NAMES.index("distance_m")
S_DC_ENERGY = SUMMARY_NAMES.index("dc_energy_j")
S_DC_DISCHARGE = SUMMARY_NAMES.index("dc_discharge_j")
S_DC_CHARGE = SUMMARY_NAMES.index("dc_charge_j")
S_REGEN_WHEEL = SUMMARY_NAMES.index("regen_wheel_j")
S_FRICTION_BRAKE = SUMMARY_NAMES.index("friction_brake_j")
S_SQ_ERR = SUMMARY_NAMES.index("sq_err_sum")
S_MAX_ABS_ERR = SUMMARY_NAMES.index("max_abs_err_mps")
S_UPSHIFTS = SUMMARY_NAMES.index("upshifts")
S_DOWNSHIFTS = SUMMARY_NAMES.index("downshifts")
S_SOC_END = SUMMARY_NAMES.index("soc_end")
S_TEMP_END = SUMMARY_NAMES.index("temp_end")
S_T_STOP = SUMMARY_NAMES.index("t_stop_s")
S_MOTOR_LOSS = SUMMARY_NAMES.index("motor_loss_j")
S_DRIVELINE_LOSS = SUMMARY_NAMES.index("driveline_loss_j")
S_T_SOC_FLOOR = SUMMARY_NAMES.index("t_soc_floor_s")


@njit(cache=True)
def _interp(x, xp, fp):
    """np.interp for short tables (clamped ends), cheaper than numba's general version."""
    if x <= xp[0]:
        return fp[0]
    last = xp.shape[0] - 1
    if x >= xp[last]:
        return fp[last]
    k = 0
    while xp[k + 1] < x:
        k += 1
    return fp[k] + (x - xp[k]) / (xp[k + 1] - xp[k]) * (fp[k + 1] - fp[k])


@njit(cache=True)
def motor_electrical_w(n_rpm, torque_nm, table, coef, map_n, map_t, map_eta):
    """DC-side electrical power of the motor (before the inverter factor) and its efficiency."""
    omega = abs(n_rpm) / RPM_PER_RAD_S
    p_mech = omega * torque_nm
    if table:
        if p_mech == 0.0:
            return 0.0, 0.0
        eta = bilinear_scalar(map_n, map_t, map_eta, abs(n_rpm), torque_nm)
        if p_mech > 0.0:
            return p_mech / max(eta, 1e-3), eta
        return p_mech * eta, eta
    if omega == 0.0 and torque_nm == 0.0:
        return 0.0, 0.0
    p_el = p_mech + parametric_loss_w(omega, torque_nm, coef)
    if p_mech > 0.0:
        eta = p_mech / p_el
    elif p_mech < 0.0:
        eta = max(p_el / p_mech, 0.0)
    else:
        eta = 0.0
    return p_el, eta


@njit(cache=True)
def _motor_speed_limit(prm, v, i_g):
    """Motor speed (rpm) at vehicle speed v through overall ratio i_g, and the torque envelope."""
    n_rpm = v / prm.wheel_radius_m * i_g * RPM_PER_RAD_S
    return n_rpm, max_torque_scalar(n_rpm, prm.peak_torque_nm, prm.peak_power_w, prm.max_speed_rpm)


@njit(cache=True)
def _driver(prm, v, vt, vt_next, a_ff, sin_th, cos_th, delta, f_drive_max, err, prev_err, integ):
    """PID on the speed error + feed-forward (road load + inertia of the target):
    throttle and brake (0..1) and the anti-windup speed-error integral (m)."""
    m, g_acc, dt = prm.mass_kg, prm.gravity_m_s2, prm.dt_s
    f_ff = m * g_acc * sin_th + prm.drag_area_half_rho_kg_m * vt_next * vt_next + delta * m * a_ff
    if vt_next > 0.0:
        f_ff += m * g_acc * prm.rolling_resistance * cos_th
    u = prm.kp_per_s * err + prm.ki_per_s2 * integ + prm.kd * (err - prev_err) / dt
    f_dem = f_ff + delta * m * u
    if f_dem >= 0.0:
        throttle = min(f_dem / f_drive_max, 1.0) if f_drive_max > 0.0 else 0.0
        brake = 0.0
    else:
        throttle = 0.0
        brake = min(-f_dem / (m * prm.brake_max_decel_m_s2), 1.0)
    saturated = (throttle >= 1.0 and err > 0.0) or (brake >= 1.0 and err < 0.0)
    if vt == 0.0 and v < 0.01:
        integ = 0.0  # standing still: nothing to integrate
    elif not saturated:
        integ = min(max(integ + err * dt, -prm.integral_limit_m), prm.integral_limit_m)
    return throttle, brake, integ


@njit(cache=True)
def _regen_fraction(prm, brake, i_g, t_max):
    """The braking schedule's "throttle": the regen torque request over the generating envelope."""
    t_env = prm.generating_torque_scale * t_max
    t_req = (prm.regen_brake_share * brake * prm.mass_kg * prm.brake_max_decel_m_s2
             * prm.wheel_radius_m * prm.driveline_efficiency / i_g)
    return min(t_req / t_env, 1.0) if t_env > 0.0 else 1.0


@njit(cache=True)
def _regen_torque_nm(prm, v, n_rpm, i_g, t_max, f_brake, soc):
    """Generating torque for the brake force: its regen share, within the envelope x torque
    fraction and the power limit, faded out at low speed, nothing at full SOC."""
    fade_span = prm.regen_fade_start_mps - prm.regen_fade_end_mps
    if fade_span > 0.0:
        fade = min(max((v - prm.regen_fade_end_mps) / fade_span, 0.0), 1.0)
    else:
        fade = 1.0 if v >= prm.regen_fade_start_mps else 0.0
    omega_m = n_rpm / RPM_PER_RAD_S
    t_lim = prm.generating_torque_scale * prm.regen_max_torque_fraction * t_max
    if omega_m > 0.0:
        t_lim = min(t_lim, prm.regen_max_power_w / omega_m)
    if soc >= prm.soc_max_pct:
        t_lim = 0.0
    t_req = prm.regen_brake_share * f_brake * prm.wheel_radius_m * prm.driveline_efficiency / i_g
    return min(t_req, t_lim * fade)


@njit(cache=True)
def _motor_torque(prm, v, n_rpm, i_g, t_max, throttle, brake, soc, interrupted):
    """Motor torque (throttle scales the envelope; braking blends regen + friction), and the
    wheel forces: traction, total brake (regen share + friction) and its regen part."""
    r, eta_t = prm.wheel_radius_m, prm.driveline_efficiency
    torque = throttle * t_max
    f_brake = brake * prm.mass_kg * prm.brake_max_decel_m_s2
    f_regen = 0.0
    if interrupted:
        torque = 0.0
    elif brake > 0.0:
        t_gen = _regen_torque_nm(prm, v, n_rpm, i_g, t_max, f_brake, soc)
        torque = -t_gen
        f_regen = t_gen * i_g / (r * eta_t)
    # negative torque is braking, already in f_brake (regen share + friction share)
    f_trac = torque * i_g * eta_t / r if torque >= 0.0 else 0.0
    return torque, f_trac, f_brake, f_regen


@njit(cache=True)
def _acceleration_m_s2(prm, v, f_trac, f_brake, sin_th, cos_th, delta):
    """MODEL-NOTES eq (1) with delta per gear and road grade (rolling only moving or driving)."""
    m, g_acc = prm.mass_kg, prm.gravity_m_s2
    f_res = m * g_acc * sin_th + prm.drag_area_half_rho_kg_m * v * v
    if v > 0.0 or f_trac > 0.0:
        f_res += m * g_acc * prm.rolling_resistance * cos_th
    return (f_trac - f_brake - f_res) / (delta * m)


@njit(cache=True)
def _dc_power_w(prm, p_el):
    """Battery-terminal demand: motor power through the inverter, plus the auxiliaries."""
    p_dc = p_el / prm.inverter_efficiency if p_el > 0.0 else p_el * prm.inverter_efficiency
    return p_dc + prm.aux_power_w


@njit(cache=True)
def _pack_terminal(prm, p_dc, cell_ocv_v, cell_r_ohm):
    """Rint pack of Ns x Np cells at power p_dc: terminal voltage and current (+ = discharge)."""
    ns = prm.cells_series
    ocv = ns * cell_ocv_v
    r_pack = ns / prm.cells_parallel * cell_r_ohm
    current = current_from_power_scalar(p_dc, ocv, r_pack)
    return ocv - current * r_pack, current


@njit(cache=True)
def _battery_step(prm, soc, temp, current, cell_r_ohm):
    """SOC (coulomb counting) and cell temperature (lumped thermal) at the next step."""
    dt = prm.dt_s
    soc_next = soc_step_pct(soc, current, dt, prm.capacity_ah, prm.charge_efficiency,
                            prm.soc_min_pct, prm.soc_max_pct)
    temp_next = cell_temp_step_c(temp, current / prm.cells_parallel, cell_r_ohm, dt,
                                 prm.cell_mass_kg, prm.cell_cp_j_kg_k, prm.cell_area_m2,
                                 prm.ambient_c, prm.cooling_threshold_c, prm.h_free_w_m2_k,
                                 prm.h_forced_w_m2_k)
    return soc_next, temp_next


@njit(cache=True)
def _accumulate_energies(s, prm, volt, current, v, f_trac, f_brake, f_regen, p_el, n_rpm,
                         torque):
    """Add one step's terminal, regen, friction, motor-loss and driveline-loss energies (J)."""
    dt, eta_t = prm.dt_s, prm.driveline_efficiency
    p_term = volt * current
    s[S_DC_ENERGY] += p_term * dt
    if p_term > 0.0:
        s[S_DC_DISCHARGE] += p_term * dt
    else:
        s[S_DC_CHARGE] -= p_term * dt
    s[S_REGEN_WHEEL] += f_regen * v * dt
    s[S_FRICTION_BRAKE] += (f_brake - f_regen) * v * dt
    s[S_MOTOR_LOSS] += abs(p_el - n_rpm / RPM_PER_RAD_S * torque) * dt
    s[S_DRIVELINE_LOSS] += (1.0 - eta_t) * f_trac / eta_t * v * dt if f_trac > 0.0 else 0.0


@njit(cache=True)
def _record(out, row, t, vt, v, throttle, brake, gear, n_rpm, torque, eta_m, volt, current,
            soc, temp, dist):
    """Write one output row (rigval.base.signals.SIM_RESULT_COLUMNS units)."""
    out[row, OUT_TIME] = t
    out[row, OUT_TARGET_SPEED] = vt * 3.6
    out[row, OUT_SPEED] = v * 3.6
    out[row, OUT_ACCEL_PEDAL] = throttle * 100.0
    out[row, OUT_BRAKE_PEDAL] = brake * 100.0
    out[row, OUT_GEAR] = gear
    out[row, OUT_MOTOR_SPEED] = n_rpm
    out[row, OUT_MOTOR_TORQUE] = torque
    out[row, OUT_MOTOR_EFFICIENCY] = eta_m
    out[row, OUT_DC_VOLTAGE] = volt
    out[row, OUT_DC_CURRENT] = current
    out[row, OUT_DC_POWER] = volt * current / 1000.0
    out[row, OUT_SOC] = soc
    out[row, OUT_BATTERY_TEMP] = temp
    out[row, OUT_DISTANCE] = dist / 1000.0


# The loop's state between two runs of steps (`run_loop` on consecutive chunks of a cycle).
STATE_NAMES = (
    "v_mps", "soc_pct", "temp_c", "distance_m", "integral_m", "prev_err_mps", "gear",
    "target_gear", "shift_left_s", "since_shift_s", "ended",
)
L_V = STATE_NAMES.index("v_mps")
L_SOC = STATE_NAMES.index("soc_pct")
L_TEMP = STATE_NAMES.index("temp_c")
L_DIST = STATE_NAMES.index("distance_m")
L_INTEG = STATE_NAMES.index("integral_m")
L_PREV_ERR = STATE_NAMES.index("prev_err_mps")
L_GEAR = STATE_NAMES.index("gear")
L_TARGET_GEAR = STATE_NAMES.index("target_gear")
L_SHIFT_LEFT = STATE_NAMES.index("shift_left_s")
L_SINCE_SHIFT = STATE_NAMES.index("since_shift_s")
L_ENDED = STATE_NAMES.index("ended")


def start_state(prm: LoopParams, v_tgt0_mps: float) -> tuple[np.ndarray, np.ndarray]:
    """The loop's state at t = 0 and an empty summary, for the first `run_loop`."""
    state = np.zeros(len(STATE_NAMES))
    state[[L_V, L_SOC, L_TEMP]] = prm.v0_mps, prm.soc0_pct, prm.temp0_c
    state[L_PREV_ERR] = v_tgt0_mps - prm.v0_mps
    state[[L_GEAR, L_TARGET_GEAR, L_SINCE_SHIFT]] = 1, 1, 1e9
    s = np.zeros(len(SUMMARY_NAMES))
    s[S_T_STOP] = np.nan
    s[S_T_SOC_FLOOR] = np.nan
    return state, s


@njit(cache=True)
def run_loop(prm, k0, n, v_tgt, a_ff, grade_rad, ratios, deltas, coef, map_n, map_t, map_eta,
             soc_frac_tab, ocv_tab, rdis_tab, rchg_tab, up_v, up_a, up_off, dn_v, dn_a, dn_off,
             bup_v, bup_a, bup_off, bdn_v, bdn_a, bdn_off, stride, out, state, s):
    """Integrate steps k0 .. of a run of n steps (inputs from index k0 on, plus the next
    step's target when there is one), filling out with the rows of the steps k % stride == 0
    and returning how many, with the state and the summary `s` carried in and out;
    state[L_ENDED] = 1 once the run ends.

    With prm.braking_schedule the TCU decides with the b* (braking) lines while braking.
    soc_frac_tab is the battery's SOC table as fractions (soc_table_pct / 100).
    """
    m = min(v_tgt.shape[0], n - k0)  # steps in this chunk
    dt = prm.dt_s
    n_gears = ratios.shape[0]
    full = prm.full_throttle

    v = state[L_V]
    soc = state[L_SOC]
    temp = state[L_TEMP]
    dist = state[L_DIST]
    integ = state[L_INTEG]
    prev_err = state[L_PREV_ERR]
    gear = int(state[L_GEAR])
    target_gear = int(state[L_TARGET_GEAR])
    shift_left_s = state[L_SHIFT_LEFT]
    since_shift_s = state[L_SINCE_SHIFT]
    row = 0
    ended = False
    for j in range(m):
        k = k0 + j
        if j == m - 1 and k != n - 1:
            break  # the last input is the next chunk's first step: its target only
        t = k * dt
        i_g, delta = ratios[gear - 1], deltas[gear - 1]
        n_rpm, t_max = _motor_speed_limit(prm, v, i_g)
        th = grade_rad[j]
        cos_th, sin_th = math.cos(th), math.sin(th)
        f_drive_max = t_max * i_g * prm.driveline_efficiency / prm.wheel_radius_m

        err = v_tgt[j] - v
        if full:
            throttle, brake = 1.0, 0.0
        else:
            vt_next = v_tgt[j + 1] if k + 1 < n else v_tgt[j]
            throttle, brake, integ = _driver(prm, v, v_tgt[j], vt_next, a_ff[j], sin_th, cos_th,
                                             delta, f_drive_max, err, prev_err, integ)
        prev_err = err

        # TCU (paper sec 4.3): a decision between shifts, after the inhibit time
        shifting = shift_left_s > 0.0
        if not shifting and since_shift_s >= prm.min_shift_interval_s:
            if brake > 0.0 and prm.braking_schedule:
                regen_frac = _regen_fraction(prm, brake, i_g, t_max)
                want = decide_scalar(gear, n_gears, v * 3.6, regen_frac, bup_v, bup_a, bup_off,
                                     bdn_v, bdn_a, bdn_off)
            else:
                want = decide_scalar(gear, n_gears, v * 3.6, throttle, up_v, up_a, up_off,
                                     dn_v, dn_a, dn_off)
            if want != gear:
                s[S_UPSHIFTS if want > gear else S_DOWNSHIFTS] += 1
                target_gear = want
                since_shift_s = 0.0
                shift_left_s = prm.shift_duration_s
                shifting = shift_left_s > 0.0
                if not shifting:
                    gear = target_gear
                    i_g, delta = ratios[gear - 1], deltas[gear - 1]
                    n_rpm, t_max = _motor_speed_limit(prm, v, i_g)
        interrupted = shifting and prm.torque_interruption

        torque, f_trac, f_brake, f_regen = _motor_torque(prm, v, n_rpm, i_g, t_max, throttle,
                                                         brake, soc, interrupted)
        acc = _acceleration_m_s2(prm, v, f_trac, f_brake, sin_th, cos_th, delta)

        # electrics: motor + inverter + auxiliaries -> Rint pack (cell tables vs SOC)
        p_el, eta_m = motor_electrical_w(n_rpm, torque, prm.motor_model_table, coef,
                                         map_n, map_t, map_eta)
        p_dc = _dc_power_w(prm, p_el)
        soc_f = soc / 100.0
        cell_ocv = _interp(soc_f, soc_frac_tab, ocv_tab)
        r_cell = _interp(soc_f, soc_frac_tab, rchg_tab if p_dc < 0.0 else rdis_tab)
        volt, current = _pack_terminal(prm, p_dc, cell_ocv, r_cell)

        if k % stride == 0 and row < out.shape[0]:
            _record(out, row, t, v_tgt[j], v, throttle, brake, gear, n_rpm, torque, eta_m,
                    volt, current, soc, temp, dist)
            row += 1

        s[S_SQ_ERR] += err * err
        s[S_MAX_ABS_ERR] = max(s[S_MAX_ABS_ERR], abs(err))
        s[S_STEPS] = k + 1
        if full and v >= prm.stop_speed_mps:
            s[S_T_STOP] = t
            ended = True
            break
        if k == n - 1:
            ended = True
            break

        # --- integrate to t_{k+1} ---
        _accumulate_energies(s, prm, volt, current, v, f_trac, f_brake, f_regen, p_el, n_rpm,
                             torque)
        v_new = max(v + acc * dt, 0.0)
        if full and v_new >= prm.stop_speed_mps and v < prm.stop_speed_mps:
            s[S_T_STOP] = t + dt * (prm.stop_speed_mps - v) / (v_new - v)
            dist += 0.5 * (v + v_new) * dt
            v = v_new
            s[S_STEPS] = k + 2
            ended = True
            break
        dist += 0.5 * (v + v_new) * dt
        v = v_new
        soc, temp = _battery_step(prm, soc, temp, current, r_cell)
        if prm.end_at_soc_floor and soc <= prm.soc_min_pct and current > 0.0:
            # the pack's window is used up: the run ends here, it never draws what it lacks
            s[S_T_SOC_FLOOR] = t + dt
            ended = True
            break
        since_shift_s += dt
        if shift_left_s > 0.0:
            shift_left_s -= dt
            if shift_left_s <= 1e-12:
                shift_left_s = 0.0
                gear = target_gear
    state[L_V] = v
    state[L_SOC] = soc
    state[L_TEMP] = temp
    state[L_DIST] = dist
    state[L_INTEG] = integ
    state[L_PREV_ERR] = prev_err
    state[L_GEAR] = gear
    state[L_TARGET_GEAR] = target_gear
    state[L_SHIFT_LEFT] = shift_left_s
    state[L_SINCE_SHIFT] = since_shift_s
    state[L_ENDED] = 1.0 if ended else 0.0
    s[S_DISTANCE] = dist
    s[S_SOC_END] = soc
    s[S_TEMP_END] = temp
    return row
