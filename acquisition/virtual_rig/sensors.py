"""What each rig.dbc message's signals carry: the plant column its sensor measures, sampled
at the frame's true time (held or interpolated on the plant's rows), ripple and noise added,
and the values its ECU computes (states, powers, multiplexer pages, rolling counters).
"""

import numpy as np
from cantools.database.can import Message as DbcMessage

from rigval.acquisition.virtual_rig.config import RigConfig
from rigval.acquisition.virtual_rig.plant import Plant
from rigval.base.constants import RPM_PER_RAD_S

# DBC signal -> the plant column it measures; the other signals are computed below.
SOURCES = {
    "MCU_Status": {"MotorSpeed": "motor_speed_rpm", "MotorTorque": "motor_torque_nm"},
    "MCU_Power": {"DcVoltage": "dc_voltage_v", "DcCurrent": "dc_current_a"},
    "MCU_Temps": {"MotorTemp": "motor_temp_c", "InverterTemp": "inverter_temp_c"},
    "TCU_Status": {"Gear": "gear", "TargetGear": "target_gear",
                   "ShiftInProgress": "shift_in_progress", "Clutch1State": "clutch1_state",
                   "Clutch2State": "clutch2_state", "ShiftPhase": "shift_phase"},
    "VCU_Driver": {"AccelPedal": "accel_pedal_pct", "BrakePedal": "brake_pedal_pct",
                   "TargetSpeed": "target_speed_kmh"},
    "VCU_Energy": {"Soc": "soc_pct", "BatteryTemp": "battery_temp_c",
                   "RangeEstimate": "range_estimate_km", "DistanceDriven": "distance_km",
                   "EnergyUsed": "energy_used_kwh"},
    "DYNO_Shaft": {"HalfshaftTorque": "halfshaft_torque_nm",
                   "OutputShaftSpeed": "output_shaft_speed_rpm"},
    "PSU_Status": {"SupplyVoltage": "supply_voltage_v", "SupplyCurrent": "supply_current_a",
                   "SupplyEnergy": "supply_energy_kwh", "SupplyOutputTemp": "supply_temp_c"},
}
SPEED_FROM_SHAFT = "VCU_Driver"  # also measures the output shaft: its vehicle speed
HELD = {"gear", "target_gear", "shift_in_progress", "clutch1_state", "clutch2_state",
        "shift_phase"}  # sampled as the last value, never interpolated
RIPPLED = {"dc_voltage_v", "supply_voltage_v"}
MCU_READY, MCU_RUNNING = 1, 2
DYNO_SPEED_CONTROL, DYNO_ROAD_LOAD = 1, 3
PSU_ON = 2
PSU_CURRENT_LIMIT_A = 600.0  # assumption: the supply's configured current limit


def measured_columns(name: str) -> list[str]:
    """The plant columns a message's sensors measure, in the order of their noise streams."""
    columns = list(SOURCES.get(name, {}).values())
    return [*columns, "output_shaft_speed_rpm"] if name == SPEED_FROM_SHAFT else columns


def _sample(columns: dict[str, np.ndarray], column: str, t_true: np.ndarray) -> np.ndarray:
    """The plant's `column` at t_true: held or interpolated on the plant's grid (the rows
    in `columns`), on the rows around t_true only: the same neighbours whatever rows the
    buffer holds beyond them."""
    grid, y = columns["time_s"], columns[column]
    lo = max(int(np.searchsorted(grid, t_true.min(), side="right")) - 1, 0)
    hi = int(np.searchsorted(grid, t_true.max(), side="left")) + 1
    grid, y = grid[lo:hi], y[lo:hi]
    if column in HELD:
        k = np.clip(np.searchsorted(grid, t_true, side="right") - 1, 0, grid.size - 1)
        return y[k]
    return np.interp(t_true, grid, y)


def _measured(columns: dict[str, np.ndarray], config: RigConfig, column: str,
              t_true: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """What the sensor sends: the true value at the sample time, ripple and noise added."""
    y = _sample(columns, column, t_true).astype(np.float64)
    if column in RIPPLED:
        y = y + config.ripple_v * np.sin(2.0 * np.pi * config.ripple_hz * t_true)
    sigma = config.noise.get(column, 0.0)
    if sigma:
        y = y + rng.normal(0.0, sigma, y.size)
    return y


def physical_values(message: DbcMessage, plant: Plant, columns: dict[str, np.ndarray],
                     config: RigConfig, t_true: np.ndarray, k: np.ndarray,
                     noise: list[np.random.Generator]) -> dict[str, np.ndarray]:
    """Every signal of frames k of `message` (sampled at t_true from the plant's
    `columns`), noise from `noise`."""
    n = t_true.size
    running = t_true >= 0.0
    name = message.name
    measured = [_measured(columns, config, col, t_true, rng)
                for col, rng in zip(measured_columns(name), noise, strict=True)]
    values = dict(zip(SOURCES.get(name, {}), measured, strict=False))
    if name == "MCU_Status":
        values["MCU_State"] = np.where(running, MCU_RUNNING, MCU_READY)
    elif name == "MCU_Power":  # the MCU computes power from its own measurements
        values["DcPower"] = values["DcVoltage"] * values["DcCurrent"] / 1e3
    elif name == SPEED_FROM_SHAFT:  # vehicle speed from the measured output-shaft speed
        shaft = measured[-1]
        values["VehicleSpeed"] = shaft / RPM_PER_RAD_S * plant.rig_vehicle.wheel_radius_m * 3.6
    elif name == "VCU_Energy":
        values["EnergyMux"] = k % 2
    elif name == "DYNO_Shaft":
        values["DynoState"] = np.where(running, DYNO_ROAD_LOAD, DYNO_SPEED_CONTROL)
    elif name == "PSU_Status":
        values["SupplyPower"] = values["SupplyVoltage"] * values["SupplyCurrent"] / 1e3
        values["SupplyState"] = np.full(n, PSU_ON)
        values["SupplyVoltageSetpoint"] = np.full(n, config.supply_voltage_v)
        values["SupplyCurrentLimit"] = np.full(n, PSU_CURRENT_LIMIT_A)
    for sig in message.signals:  # rolling counters: +1 per frame sent (lost ones too)
        if sig.name.endswith("Counter"):
            values[sig.name] = k % (1 << sig.length)
    return values
