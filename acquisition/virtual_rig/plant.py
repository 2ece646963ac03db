"""The rig's plant: the simulator run with the rig's controller, shift timing and shift
hysteresis, then the
rig's own electrics (380 V supply, no battery), sensors-free "true" values on a 10 ms grid.

Returns true physical values on the simulator's timeline; noise, quantisation, the logger
clock and the bus come later (`rigval.acquisition.virtual_rig.traffic`).
"""

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from scipy.signal import lfilter

from rigval.acquisition.virtual_rig.config import RigConfig
from rigval.base.constants import RPM_PER_RAD_S
from rigval.sims.cycles import Cycle, load_cycle
from rigval.sims.shift_schedule import ShiftLine, ShiftSchedule, resolve_schedule
from rigval.sims.simulate import simulate
from rigval.sims.vehicle import Vehicle, load_vehicle

NO_FEEDFORWARD_PREVIEW_S = 1e6  # the sim's feed-forward slope over 1e6 s is ~0: PI only
# Thermal models of the rig's machines (assumption: first-order, water-cooled at the lab's
# ambient temperature, RigConfig.ambient_temp_c).
MOTOR_THERMAL = (0.015, 900.0)  # K/W, s: +6 K at 400 W of motor loss
INVERTER_THERMAL = (0.04, 120.0)
INVERTER_LOSS_SHARE = 0.3  # assumption: share of the DC -> shaft loss in the inverter
SUPPLY_TEMP = (25.0, 0.0001)  # degC at no load, K/W of output power


@dataclass
class Plant:
    """True rig values on the simulator timeline (`frame`, 10 ms rows) and what made them:
    the requested schedule and vehicle, and the rig's versions the plant actually ran."""

    frame: pd.DataFrame
    cycle: Cycle
    schedule: ShiftSchedule
    vehicle: Vehicle
    rig_vehicle: Vehicle
    rig_schedule: ShiftSchedule


def rig_vehicle(vehicle: Vehicle, config: RigConfig) -> Vehicle:
    """The vehicle as the rig runs it: the VCU's driver tuning and the DCT's shift timing."""
    driver = replace(vehicle.driver, kp_per_s=config.driver_kp_per_s,
                     ki_per_s2=config.driver_ki_per_s2)
    if not config.driver_feedforward:
        driver = replace(driver, preview_s=NO_FEEDFORWARD_PREVIEW_S)
    transmission = replace(vehicle.transmission, shift_duration_s=config.shift_duration_s,
                           min_time_between_shifts_s=config.min_time_between_shifts_s)
    battery = replace(vehicle.battery, thermal=replace(
        vehicle.battery.thermal, ambient_temp_c=config.ambient_temp_c,
        initial_temp_c=config.ambient_temp_c))
    if not config.lv_from_supply:
        battery = replace(battery, aux_power_w=0.0)
    return replace(vehicle, driver=driver, transmission=transmission, battery=battery)


def rig_schedule(schedule: ShiftSchedule, config: RigConfig) -> ShiftSchedule:
    """The schedule as the rig's TCU applies it: up-shift lines moved `shift_hysteresis_kmh`
    to higher speed, down-shift lines as far to lower speed (never below 0), so a speed
    overshoot just past a line commits no shift. Same name: it is the same schedule."""
    h = config.shift_hysteresis_kmh
    if h == 0.0:
        return schedule

    def moved(line: ShiftLine, dv_kmh: float) -> ShiftLine:
        return ShiftLine(tuple(max(v + dv_kmh, 0.0) for v in line.speed_kmh), line.throttle)

    return replace(schedule, upshift=tuple(moved(line, h) for line in schedule.upshift),
                   downshift=tuple(moved(line, -h) for line in schedule.downshift))


def run_plant(cycle: Cycle | str, schedule: ShiftSchedule | str = "general",
              vehicle: Vehicle | str | None = None, config: RigConfig | None = None) -> Plant:
    """Simulate the rig on `cycle`: the sim's mechanics, the rig's electrics and SOC."""
    config = config or RigConfig()
    config.check()
    vehicle = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    cycle = cycle if isinstance(cycle, Cycle) else load_cycle(cycle)
    schedule = resolve_schedule(schedule, vehicle)
    rig = rig_vehicle(vehicle, config)
    tcu = rig_schedule(schedule, config)
    dt = config.plant_dt_s
    # the rig's 380 V supply has no SOC window: the plant drives the whole cycle, and the
    # analysis ends a range test where the rig SOC (from DC current) reaches the floor
    soc0_pct = min(config.soc0_pct, vehicle.battery.soc_max_pct)
    sim = simulate(rig, cycle, tcu, dt_s=dt, soc0_pct=soc0_pct, end_at_soc_floor=False)
    f = sim.frame
    out = pd.DataFrame({
        "time_s": f["time_s"].to_numpy(),
        "target_speed_kmh": f["target_speed_kmh"].to_numpy(),
        "vehicle_speed_kmh": f["vehicle_speed_kmh"].to_numpy(),
        "accel_pedal_pct": f["accel_pedal_pct"].to_numpy(),
        "brake_pedal_pct": f["brake_pedal_pct"].to_numpy(),
        "gear": f["gear"].to_numpy(np.int64),
        "motor_speed_rpm": f["motor_speed_rpm"].to_numpy(),
        "motor_torque_nm": f["motor_torque_nm"].to_numpy(),
        "battery_temp_c": f["battery_temp_c"].to_numpy(),
    })
    _add_transmission(out, rig)
    _add_electrics(out, config, rig, f, dt)
    _add_temperatures(out, dt, config.ambient_temp_c)
    return Plant(out, cycle, schedule, vehicle, rig, tcu)


def _add_transmission(out: pd.DataFrame, rig: Vehicle) -> None:
    """Target gear, shift phases, clutch states, half-shaft torque and output-shaft speed."""
    tr = rig.transmission
    gear = out["gear"].to_numpy()
    n = gear.size
    dt = float(out["time_s"].iloc[1] - out["time_s"].iloc[0]) if n > 1 else 0.01
    steps = max(int(round(tr.shift_duration_s / dt)), 1)
    target = gear.copy()
    phase = np.zeros(n, np.int64)
    shifting = np.zeros(n, np.int64)
    clutch1 = np.where(gear == 1, 2, 0)
    clutch2 = np.where(gear >= 2, 2, 0)
    # the sim engages the new gear at the end of the handover: the shift began `steps` before
    for k in np.flatnonzero(np.diff(gear) != 0) + 1:
        lo = max(k - steps, 0)
        target[lo:k] = gear[k]
        shifting[lo:k] = 1
        mid = lo + (k - lo) // 2
        phase[lo:mid] = 1  # torque phase
        phase[mid:k] = 2  # inertia phase
        phase[k:min(k + 10, n)] = 3  # complete
        clutch1[lo:k] = 1
        clutch2[lo:k] = 1
    ratio = np.asarray(tr.ratios)[np.clip(gear, 1, tr.n_gears) - 1]
    torque = out["motor_torque_nm"].to_numpy()
    eta = tr.efficiency
    out["target_gear"] = target
    out["shift_in_progress"] = shifting
    out["shift_phase"] = phase
    out["clutch1_state"] = clutch1
    out["clutch2_state"] = clutch2
    out["halfshaft_torque_nm"] = np.where(torque >= 0, torque * ratio * eta, torque * ratio / eta)
    v_mps = out["vehicle_speed_kmh"].to_numpy() / 3.6
    out["output_shaft_speed_rpm"] = v_mps / rig.wheel_radius_m * RPM_PER_RAD_S


def _add_electrics(out: pd.DataFrame, config: RigConfig, rig: Vehicle, f: pd.DataFrame,
                   dt: float) -> None:
    """380 V supply with droop: the inverter draws the sim's DC power from it, and the VCU
    counts the DC current into its simulated SOC (paper sec 6, coulomb form)."""
    p_w = f["dc_voltage_v"].to_numpy() * f["dc_current_a"].to_numpy()
    v0 = config.supply_voltage_v
    r = config.supply_droop_ohm + config.cable_resistance_ohm
    # V = V0 - R I and P = V I  ->  I = (V0 - sqrt(V0^2 - 4 R P)) / (2 R)
    disc = np.maximum(v0 * v0 - 4.0 * r * p_w, 0.0)
    current = (v0 - np.sqrt(disc)) / (2.0 * r) if r > 0 else p_w / v0
    supply_v = v0 - config.supply_droop_ohm * current  # ripple: added at each sample time
    link_v = supply_v - config.cable_resistance_ohm * current
    battery = rig.battery
    counted = np.where(current > 0, current, current * battery.charge_coulombic_efficiency)
    charge_ah = np.concatenate([[0.0], np.cumsum(0.5 * (counted[1:] + counted[:-1]) * dt)]) / 3600
    soc = config.soc0_pct - 100.0 * charge_ah / battery.capacity_ah
    power_link = link_v * current
    power_supply = supply_v * current
    out["dc_voltage_v"] = link_v
    out["dc_current_a"] = current
    out["dc_power_kw"] = power_link / 1e3
    out["supply_voltage_v"] = supply_v
    out["supply_current_a"] = current
    out["supply_power_kw"] = power_supply / 1e3
    out["supply_energy_kwh"] = _cumulative(power_supply, dt) / 3.6e6
    out["energy_used_kwh"] = _cumulative(power_link, dt) / 3.6e6
    out["soc_pct"] = soc
    out["distance_km"] = _cumulative(out["vehicle_speed_kmh"].to_numpy() / 3.6, dt) / 1e3
    used = config.soc0_pct - soc
    window = soc - battery.soc_min_pct
    with np.errstate(divide="ignore", invalid="ignore"):
        estimate = np.where(used > 0.05, out["distance_km"].to_numpy() * window / used, 0.0)
    out["range_estimate_km"] = np.clip(estimate, 0.0, 999.0)
    shaft_w = out["motor_speed_rpm"].to_numpy() / RPM_PER_RAD_S * out["motor_torque_nm"].to_numpy()
    out["drive_loss_w"] = np.abs(power_link - shaft_w)


def _cumulative(rate: np.ndarray, dt: float) -> np.ndarray:
    """Trapezoidal running integral of a uniformly sampled rate."""
    return np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)])


def _first_order(loss_w: np.ndarray, dt: float, k_per_w: float, tau_s: float) -> np.ndarray:
    """Temperature rise of a first-order thermal model driven by a loss, from 0 K."""
    a = np.exp(-dt / tau_s)
    return lfilter([k_per_w * (1.0 - a)], [1.0, -a], loss_w)


def _add_temperatures(out: pd.DataFrame, dt: float, coolant_c: float) -> None:
    loss = out["drive_loss_w"].to_numpy()
    out["motor_temp_c"] = coolant_c + _first_order(loss * (1 - INVERTER_LOSS_SHARE), dt,
                                                   *MOTOR_THERMAL)
    out["inverter_temp_c"] = coolant_c + _first_order(loss * INVERTER_LOSS_SHARE, dt,
                                                      *INVERTER_THERMAL)
    out["supply_temp_c"] = SUPPLY_TEMP[0] + SUPPLY_TEMP[1] * np.abs(
        out["supply_power_kw"].to_numpy() * 1e3)
