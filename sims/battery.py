"""Rint battery pack: OCV and resistance vs SOC, current from power, SOC and lumped thermal.

Per-cell tables scale to the pack: V_oc = Ns * v_cell(SOC), R = Ns / Np * r_cell(SOC),
current > 0 discharges. The numpy functions take arrays; the `*_scalar` twins are the
numba kernels the step loop calls (tests check both agree).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rigval.sims.vehicle import Battery, BatteryThermal

FORCED_CONVECTION_REF_W_M2_K = 30.0  # MODEL-NOTES: h = 30 * (v_air / 5 m/s)^0.8
FORCED_CONVECTION_REF_AIR_MPS = 5.0


def pack_ocv_v(soc_pct, battery: Battery) -> np.ndarray:
    """Pack open-circuit voltage at SOC (%), linear in the cell table."""
    cell = np.interp(np.asarray(soc_pct, float) / 100.0, battery.soc_table_fraction,
                     battery.ocv_table_v)
    return battery.cells_series * cell


def pack_resistance_ohm(soc_pct, battery: Battery, charging) -> np.ndarray:
    """Pack resistance at SOC (%): R_charge where `charging`, else R_discharge."""
    soc = np.asarray(soc_pct, float) / 100.0
    r_dis = np.interp(soc, battery.soc_table_fraction, battery.r_discharge_table_ohm)
    r_chg = np.interp(soc, battery.soc_table_fraction, battery.r_charge_table_ohm)
    cell = np.where(charging, r_chg, r_dis)
    return battery.cells_series / battery.cells_parallel * cell


def current_from_power_a(power_w, ocv_v, r_ohm) -> np.ndarray:
    """Terminal power -> current, I = (Voc - sqrt(Voc^2 - 4RP)) / 2R, capped at P = Voc^2/4R."""
    p = np.minimum(np.asarray(power_w, float), np.asarray(ocv_v) ** 2 / (4.0 * np.asarray(r_ohm)))
    return (ocv_v - np.sqrt(ocv_v**2 - 4.0 * r_ohm * p)) / (2.0 * r_ohm)


@njit(cache=True)
def current_from_power_scalar(power_w, ocv_v, r_ohm):
    """Scalar twin of `current_from_power_a` for the compiled loop."""
    p = min(power_w, ocv_v * ocv_v / (4.0 * r_ohm))
    return (ocv_v - np.sqrt(ocv_v * ocv_v - 4.0 * r_ohm * p)) / (2.0 * r_ohm)


@njit(cache=True)
def soc_step_pct(soc_pct, current_a, dt_s, capacity_ah, charge_efficiency, soc_min_pct,
                 soc_max_pct):
    """Coulomb counting over one step; charge current counts eta_c, result clamped."""
    eta = charge_efficiency if current_a < 0.0 else 1.0
    soc = soc_pct - 100.0 * eta * current_a * dt_s / (3600.0 * capacity_ah)
    return min(max(soc, soc_min_pct), soc_max_pct)


def forced_convection_w_m2_k(thermal: BatteryThermal) -> float:
    """Forced-air coefficient at the cooling air speed: h = 30 (v_air / 5 m/s)^0.8."""
    return FORCED_CONVECTION_REF_W_M2_K * (
        thermal.forced_air_speed_mps / FORCED_CONVECTION_REF_AIR_MPS) ** 0.8


def convection_w_m2_k(temp_c, thermal: BatteryThermal):
    """Free convection at or below the cooling threshold, forced above it."""
    return np.where(np.asarray(temp_c) > thermal.cooling_threshold_c,
                    forced_convection_w_m2_k(thermal), thermal.free_convection_w_m2_k)


@njit(cache=True)
def cell_temp_step_c(temp_c, cell_current_a, cell_r_ohm, dt_s, mass_kg, cp_j_kg_k, area_m2,
                     ambient_c, threshold_c, h_free_w_m2_k, h_forced_w_m2_k):
    """Explicit Euler step of m cp dT/dt = I^2 R - h A (T - T_amb) for one cell."""
    h = h_forced_w_m2_k if temp_c > threshold_c else h_free_w_m2_k
    q_w = cell_current_a * cell_current_a * cell_r_ohm - h * area_m2 * (temp_c - ambient_c)
    return temp_c + q_w * dt_s / (mass_kg * cp_j_kg_k)
