"""The compiled forward-facing step loop: driver -> TCU -> motor -> driveline -> car -> battery.

One explicit-Euler step per dt. Scalar parameters travel in one float array indexed by the
P_* constants (built by `rigval.sims.simulate.pack_params`); tables travel as arrays. Row k of the
output holds the state at t_k and the commands applied over [t_k, t_k + dt).
"""

import math

import numpy as np
from numba import njit

from rigval.base.constants import RPM_PER_RAD_S
from rigval.sims.battery import cell_temp_step_c, current_from_power_scalar, soc_step_pct
from rigval.sims.motor import bilinear_scalar, max_torque_scalar, parametric_loss_w
from rigval.sims.shift_schedule import decide_scalar

PARAM_NAMES = (
    "dt_s", "mass_kg", "gravity_m_s2", "rolling_resistance", "drag_area_half_rho",
    "wheel_radius_m", "driveline_efficiency", "peak_torque_nm", "peak_power_w",
    "max_speed_rpm", "generating_torque_scale", "inverter_efficiency", "motor_model_table",
    "regen_max_power_w", "regen_max_torque_fraction", "regen_brake_share", "regen_fade_start_mps",
    "regen_fade_end_mps", "brake_max_decel_m_s2", "shift_duration_s", "min_shift_interval_s",
    "torque_interruption", "kp", "ki", "kd", "integral_limit", "cells_series", "cells_parallel",
    "capacity_ah", "soc_min_pct", "soc_max_pct", "charge_efficiency", "aux_power_w", "soc0_pct",
    "cell_mass_kg", "cell_cp", "cell_area_m2", "ambient_c", "temp0_c", "cooling_threshold_c",
    "h_free", "h_forced", "full_throttle", "stop_speed_mps", "v0_mps", "braking_schedule",
)
P = {name: k for k, name in enumerate(PARAM_NAMES)}
(P_DT, P_MASS, P_G, P_F, P_AERO, P_R, P_ETA, P_TPK, P_PPK, P_NMAX, P_GEN, P_INV, P_TABLE,
 P_RG_P, P_RG_T, P_RG_SH, P_RG_V1, P_RG_V0, P_BRK, P_SH_DUR, P_SH_MIN, P_SH_INT, P_KP, P_KI, P_KD,
 P_ILIM, P_NS, P_NP, P_QAH, P_SOCMIN, P_SOCMAX, P_ETAC, P_AUX, P_SOC0, P_CM, P_CCP, P_CA,
 P_TAMB, P_T0, P_TTH, P_HFREE, P_HFORCED, P_FULL, P_STOP, P_V0, P_BRAKE_SCHED) = range(len(PARAM_NAMES))

OUT_COLUMNS = 15  # rigval.base.signals.SIM_RESULT_COLUMNS, in that order
SUMMARY_NAMES = (
    "steps", "distance_m", "dc_energy_j", "dc_discharge_j", "dc_charge_j", "regen_wheel_j",
    "friction_brake_j", "sq_err_sum", "max_abs_err_mps", "upshifts", "downshifts", "soc_end",
    "temp_end", "t_stop_s", "motor_loss_j", "driveline_loss_j",
)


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
def run_loop(p, v_tgt, a_ff, grade_rad, ratios, deltas, coef, map_n, map_t, map_eta,
             soc_tab, ocv_tab, rdis_tab, rchg_tab, up_v, up_a, up_off, dn_v, dn_a, dn_off,
             bup_v, bup_a, bup_off, bdn_v, bdn_a, bdn_off, stride, out):
    """Integrate len(v_tgt) - 1 steps; fill out[::stride] rows; return the summary array.

    With p[P_BRAKE_SCHED] set, the TCU decides with the b* (braking) lines while braking,
    using the regen torque request as a fraction of the generating envelope as "throttle".
    """
    n = v_tgt.shape[0]
    dt = p[P_DT]
    m = p[P_MASS]
    g_acc = p[P_G]
    r = p[P_R]
    eta_t = p[P_ETA]
    n_gears = ratios.shape[0]
    table = p[P_TABLE] > 0.5
    full = p[P_FULL] > 0.5
    ns, npar = p[P_NS], p[P_NP]
    h_free, h_forced = p[P_HFREE], p[P_HFORCED]
    s = np.zeros(len(SUMMARY_NAMES))
    s[13] = np.nan

    v = p[P_V0]
    soc = p[P_SOC0]
    temp = p[P_T0]
    dist = 0.0
    integ = 0.0
    prev_err = v_tgt[0] - v
    gear = 1
    target_gear = 1
    shift_left = 0.0
    since_shift = 1e9
    row = 0
    for k in range(n):
        t = k * dt
        i_g = ratios[gear - 1]
        delta = deltas[gear - 1]
        th = grade_rad[k]
        cos_th, sin_th = math.cos(th), math.sin(th)
        n_rpm = v / r * i_g * RPM_PER_RAD_S
        t_max = max_torque_scalar(n_rpm, p[P_TPK], p[P_PPK], p[P_NMAX])
        f_drive_max = t_max * i_g * eta_t / r

        # --- driver: PID on speed error + feed-forward (road load + inertia of the target) ---
        err = v_tgt[k] - v
        if full:
            throttle, brake = 1.0, 0.0
        else:
            vt_next = v_tgt[k + 1] if k + 1 < n else v_tgt[k]
            f_ff = m * g_acc * sin_th + p[P_AERO] * vt_next * vt_next + delta * m * a_ff[k]
            if vt_next > 0.0:
                f_ff += m * g_acc * p[P_F] * cos_th
            u = p[P_KP] * err + p[P_KI] * integ + p[P_KD] * (err - prev_err) / dt
            f_dem = f_ff + delta * m * u
            if f_dem >= 0.0:
                throttle = min(f_dem / f_drive_max, 1.0) if f_drive_max > 0.0 else 0.0
                brake = 0.0
            else:
                throttle = 0.0
                brake = min(-f_dem / (m * p[P_BRK]), 1.0)
            saturated = (throttle >= 1.0 and err > 0.0) or (brake >= 1.0 and err < 0.0)
            if v_tgt[k] == 0.0 and v < 0.01:
                integ = 0.0  # standing still: nothing to integrate
            elif not saturated:
                integ = min(max(integ + err * dt, -p[P_ILIM]), p[P_ILIM])
        prev_err = err

        # --- transmission control unit: paper sec 4.3 logic, timing from the vehicle file ---
        shifting = shift_left > 0.0
        if not shifting and since_shift >= p[P_SH_MIN]:
            if brake > 0.0 and p[P_BRAKE_SCHED] > 0.5:
                t_env = p[P_GEN] * t_max
                t_req = p[P_RG_SH] * brake * m * p[P_BRK] * r * eta_t / i_g
                regen_frac = min(t_req / t_env, 1.0) if t_env > 0.0 else 1.0
                want = decide_scalar(gear, n_gears, v * 3.6, regen_frac, bup_v, bup_a, bup_off,
                                     bdn_v, bdn_a, bdn_off)
            else:
                want = decide_scalar(gear, n_gears, v * 3.6, throttle, up_v, up_a, up_off,
                                     dn_v, dn_a, dn_off)
            if want != gear:
                if want > gear:
                    s[9] += 1
                else:
                    s[10] += 1
                target_gear = want
                since_shift = 0.0
                shift_left = p[P_SH_DUR]
                shifting = shift_left > 0.0
                if not shifting:
                    gear = target_gear
                    i_g = ratios[gear - 1]
                    delta = deltas[gear - 1]
                    n_rpm = v / r * i_g * RPM_PER_RAD_S
                    t_max = max_torque_scalar(n_rpm, p[P_TPK], p[P_PPK], p[P_NMAX])
        interrupted = shifting and p[P_SH_INT] > 0.5

        # --- motor torque: throttle scales the envelope; braking blends regen + friction ---
        torque = throttle * t_max
        f_brake = brake * m * p[P_BRK]
        f_regen = 0.0
        if interrupted:
            torque = 0.0
        elif brake > 0.0:
            fade_span = p[P_RG_V1] - p[P_RG_V0]
            if fade_span > 0.0:
                fade = min(max((v - p[P_RG_V0]) / fade_span, 0.0), 1.0)
            else:
                fade = 1.0 if v >= p[P_RG_V1] else 0.0
            omega_m = n_rpm / RPM_PER_RAD_S
            t_lim = p[P_GEN] * p[P_RG_T] * t_max
            if omega_m > 0.0:
                t_lim = min(t_lim, p[P_RG_P] / omega_m)
            if soc >= p[P_SOCMAX]:
                t_lim = 0.0
            t_gen = min(p[P_RG_SH] * f_brake * r * eta_t / i_g, t_lim * fade)
            torque = -t_gen
            f_regen = t_gen * i_g / (r * eta_t)
        # negative torque is braking, already in f_brake (regen share + friction share)
        f_trac = torque * i_g * eta_t / r if torque >= 0.0 else 0.0

        # --- vehicle: MODEL-NOTES eq (1) with delta per gear and road grade ---
        f_res = m * g_acc * sin_th + p[P_AERO] * v * v
        if v > 0.0 or f_trac > 0.0:
            f_res += m * g_acc * p[P_F] * cos_th
        acc = (f_trac - f_brake - f_res) / (delta * m)

        # --- electrics: motor + inverter + auxiliaries -> Rint pack ---
        p_el, eta_m = motor_electrical_w(n_rpm, torque, table, coef, map_n, map_t, map_eta)
        p_dc = p_el / p[P_INV] if p_el > 0.0 else p_el * p[P_INV]
        p_dc += p[P_AUX]
        soc_f = soc / 100.0
        ocv = ns * _interp(soc_f, soc_tab, ocv_tab)
        r_cell = _interp(soc_f, soc_tab, rchg_tab if p_dc < 0.0 else rdis_tab)
        r_pack = ns / npar * r_cell
        current = current_from_power_scalar(p_dc, ocv, r_pack)
        volt = ocv - current * r_pack

        if k % stride == 0 and row < out.shape[0]:
            out[row, 0] = t
            out[row, 1] = v_tgt[k] * 3.6
            out[row, 2] = v * 3.6
            out[row, 3] = throttle * 100.0
            out[row, 4] = brake * 100.0
            out[row, 5] = gear
            out[row, 6] = n_rpm
            out[row, 7] = torque
            out[row, 8] = eta_m
            out[row, 9] = volt
            out[row, 10] = current
            out[row, 11] = volt * current / 1000.0
            out[row, 12] = soc
            out[row, 13] = temp
            out[row, 14] = dist / 1000.0
            row += 1

        abs_err = abs(err)
        s[7] += err * err
        s[8] = max(s[8], abs_err)
        s[0] = k + 1
        if full and v >= p[P_STOP]:
            s[13] = t
            break
        if k == n - 1:
            break

        # --- integrate to t_{k+1} ---
        p_term = volt * current
        s[2] += p_term * dt
        if p_term > 0.0:
            s[3] += p_term * dt
        else:
            s[4] -= p_term * dt
        s[5] += f_regen * v * dt
        s[6] += (f_brake - f_regen) * v * dt
        s[14] += abs(p_el - n_rpm / RPM_PER_RAD_S * torque) * dt
        s[15] += (1.0 - eta_t) * f_trac / eta_t * v * dt if f_trac > 0.0 else 0.0
        v_new = max(v + acc * dt, 0.0)
        if full and v_new >= p[P_STOP] and v < p[P_STOP]:
            s[13] = t + dt * (p[P_STOP] - v) / (v_new - v)
            dist += 0.5 * (v + v_new) * dt
            v = v_new
            s[0] = k + 2
            break
        dist += 0.5 * (v + v_new) * dt
        v = v_new
        soc = soc_step_pct(soc, current, dt, p[P_QAH], p[P_ETAC], p[P_SOCMIN], p[P_SOCMAX])
        temp = cell_temp_step_c(temp, current / npar, r_cell, dt, p[P_CM], p[P_CCP], p[P_CA],
                                p[P_TAMB], p[P_TTH], h_free, h_forced)
        since_shift += dt
        if shift_left > 0.0:
            shift_left -= dt
            if shift_left <= 1e-12:
                shift_left = 0.0
                gear = target_gear
    s[1] = dist
    s[11] = soc
    s[12] = temp
    return s, row
