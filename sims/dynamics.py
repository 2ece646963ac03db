"""Longitudinal dynamics, MODEL-NOTES eq (1), vectorised in numpy.

The compiled step loop uses the same equations; these functions are the readable reference
(and what shift-schedule design needs: acceleration curves per gear and throttle, Fig. 1).
"""

from __future__ import annotations

import numpy as np

from rigval.base.constants import RPM_PER_RAD_S
from rigval.sims.motor import max_torque_nm
from rigval.sims.vehicle import Vehicle


def road_load_force_n(vehicle: Vehicle, speed_mps, grade_pct=0.0) -> np.ndarray:
    """m g f cos(a) + m g sin(a) + 1/2 rho C_D A v^2 (rolling term only while moving)."""
    v = np.asarray(speed_mps, float)
    a = np.arctan(np.asarray(grade_pct, float) / 100.0)
    rl, m = vehicle.road_load, vehicle.mass_kg
    rolling = np.where(v > 0, m * rl.gravity_m_s2 * rl.rolling_resistance * np.cos(a), 0.0)
    aero = 0.5 * rl.air_density_kg_m3 * rl.drag_coefficient * rl.frontal_area_m2 * v**2
    return rolling + m * rl.gravity_m_s2 * np.sin(a) + aero


def motor_speed_rpm(vehicle: Vehicle, speed_mps, gear) -> np.ndarray:
    """Motor speed for a vehicle speed in a gear (1-based), overall ratio incl. final drive."""
    ratio = np.asarray(vehicle.transmission.ratios)[np.asarray(gear) - 1]
    return np.asarray(speed_mps, float) / vehicle.wheel_radius_m * ratio * RPM_PER_RAD_S


def tractive_force_n(vehicle: Vehicle, motor_torque_nm, gear) -> np.ndarray:
    """Wheel force T i eta / r while motoring; T i / (r eta) while generating (losses brake)."""
    t = np.asarray(motor_torque_nm, float)
    ratio = np.asarray(vehicle.transmission.ratios)[np.asarray(gear) - 1]
    eta, r = vehicle.transmission.efficiency, vehicle.wheel_radius_m
    return np.where(t >= 0, t * ratio * eta / r, t * ratio / (r * eta))


def acceleration_m_s2(vehicle: Vehicle, speed_mps, throttle, gear, grade_pct=0.0) -> np.ndarray:
    """Eq (1) at throttle alpha (T = alpha T_max(n)), with delta of the gear."""
    torque = np.asarray(throttle, float) * max_torque_nm(motor_speed_rpm(vehicle, speed_mps, gear),
                                                         vehicle.motor)
    delta = np.asarray(vehicle.transmission.rotating_mass_factors)[np.asarray(gear) - 1]
    net = tractive_force_n(vehicle, torque, gear) - road_load_force_n(vehicle, speed_mps, grade_pct)
    return net / (delta * vehicle.mass_kg)
