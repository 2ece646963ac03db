"""The rig's CAN traffic: every rig.dbc message at its cycle time, sampled from the plant,
with sensor noise, DBC quantisation (cantools' rules, vectorised), the logger's clock
(offset + drift), send jitter, error frames and lost frames. Deterministic per seed.

Per message, all its samples are computed and encoded at once (numpy), no per-frame Python.
"""

from dataclasses import dataclass, field

import numpy as np
from cantools.database.can import Database
from cantools.database.can import Message as DbcMessage

from rigval.acquisition.raw_frames import (
    FD_DLC_TO_LEN,
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_EXTENDED,
    FLAG_FD,
    RawFrames,
)
from rigval.acquisition.virtual_rig.config import RigConfig
from rigval.acquisition.virtual_rig.encode import encode_columns
from rigval.acquisition.virtual_rig.plant import Plant
from rigval.base.constants import RPM_PER_RAD_S
from rigval.base.errors import RigvalError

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
HELD = {"gear", "target_gear", "shift_in_progress", "clutch1_state", "clutch2_state",
        "shift_phase"}  # sampled as the last value, never interpolated
RIPPLED = {"dc_voltage_v", "supply_voltage_v"}
MCU_READY, MCU_RUNNING = 1, 2
DYNO_SPEED_CONTROL, DYNO_ROAD_LOAD = 1, 3
PSU_ON = 2
PSU_CURRENT_LIMIT_A = 600.0  # assumption: the supply's configured current limit


@dataclass
class Traffic:
    """All frames of a session (time-sorted, rig clock) and what the rig did to them."""

    frames: RawFrames
    start_ns: int
    duration_s: float
    stats: dict = field(default_factory=dict)  # frames, error_frames, lost_frames


def rig_duration_s(plant: Plant, config: RigConfig) -> float:
    """Rig-clock length of a whole session: pre-roll, the cycle, post-roll, with drift."""
    true_s = config.clock_offset_s + plant.cycle.duration_s + config.post_roll_s
    return true_s * (1.0 + config.clock_drift_ppm * 1e-6)


def generate_traffic(plant: Plant, db: Database, config: RigConfig, start_ns: int,
                     duration_s: float | None = None, bus_name: str = "rig") -> Traffic:
    """Frames of every cyclic message of `db` over `duration_s` of rig clock from start_ns,
    each on its bus (`config.message_buses`; without one, all on `bus_name`)."""
    total_s = rig_duration_s(plant, config) if duration_s is None else float(duration_s)
    rng = np.random.default_rng(config.seed)
    messages = [m for m in sorted(db.messages, key=lambda m: m.frame_id) if m.cycle_time]
    unknown = sorted(set(config.message_buses) - {m.name for m in db.messages})
    if unknown:
        raise RigvalError(f"message_buses: no message {unknown[0]!r} in the DBC")
    bus_names = (config.bus_names([m.name for m in messages]) if config.message_buses
                 else [bus_name])
    parts = [_message_frames(m, plant, config, total_s, rng) for m in messages]
    parts.append(_error_frames(config, total_s, rng))
    # each message's frames on its bus; error frames taken in turn by the buses
    bus_of_part = [bus_names.index(config.bus_of(m.name)) if config.message_buses else 0
                   for m in messages]
    buses = np.concatenate([np.full(p[0].size, b, np.uint16)
                            for p, b in zip(parts[:-1], bus_of_part, strict=True)]
                           + [np.arange(parts[-1][0].size, dtype=np.uint16) % len(bus_names)])
    taus = np.concatenate([p[0] for p in parts])
    width = max(p[4].shape[1] for p in parts)
    data = np.concatenate([np.pad(p[4], ((0, 0), (0, width - p[4].shape[1]))) for p in parts])
    ids = np.concatenate([p[1] for p in parts])
    flags = np.concatenate([p[2] for p in parts])
    lengths = np.concatenate([p[3] for p in parts])
    lost = rng.random(taus.size) < config.lost_frame_probability
    lost &= (flags & FLAG_ERROR) == 0
    keep = ~lost
    ts = start_ns + np.round(taus[keep] * 1e9).astype(np.int64)
    order = np.argsort(ts, kind="stable")
    lengths = lengths[keep][order]
    frames = RawFrames(
        timestamp_ns=ts[order], arbitration_id=ids[keep][order], flags=flags[keep][order],
        dlc=np.searchsorted(FD_DLC_TO_LEN, lengths).astype(np.uint8), length=lengths,
        data=data[keep][order], bus=buses[keep][order], bus_names=bus_names)
    errors = int(np.count_nonzero(frames.flags & FLAG_ERROR))
    stats = {"frames": len(frames), "error_frames": errors, "lost_frames": int(lost.sum())}
    return Traffic(frames, int(start_ns), total_s, stats)


def _message_frames(message: DbcMessage, plant: Plant, config: RigConfig, total_s: float,
                    rng: np.random.Generator):
    cycle_s = message.cycle_time / 1000.0
    phase = rng.uniform(0.0, cycle_s)
    n = int(np.floor((total_s - phase) / cycle_s)) + 1 if total_s > phase else 0
    tau = phase + np.arange(n) * cycle_s + rng.normal(0.0, config.send_jitter_s, n)
    tau = np.clip(tau, 0.0, None)
    t_true = tau / (1.0 + config.clock_drift_ppm * 1e-6) - config.clock_offset_s
    physical = _physical_values(message, plant, config, t_true, rng)
    payload = encode_columns(message, physical, n)
    flags = (FLAG_EXTENDED if message.is_extended_frame else 0) | (
        FLAG_FD | FLAG_BRS if message.is_fd else 0)
    return (tau, np.full(n, message.frame_id, np.uint32), np.full(n, flags, np.uint8),
            np.full(n, message.length, np.uint8), payload)


def _sample(plant: Plant, column: str, t_true: np.ndarray) -> np.ndarray:
    grid = plant.frame["time_s"].to_numpy()
    y = plant.frame[column].to_numpy()
    if column in HELD:
        k = np.clip(np.searchsorted(grid, t_true, side="right") - 1, 0, grid.size - 1)
        return y[k]
    return np.interp(t_true, grid, y)


def _measured(plant: Plant, config: RigConfig, column: str, t_true: np.ndarray,
              rng: np.random.Generator) -> np.ndarray:
    """What the sensor sends: the true value at the sample time, ripple and noise added."""
    y = _sample(plant, column, t_true).astype(np.float64)
    if column in RIPPLED:
        y = y + config.ripple_v * np.sin(2.0 * np.pi * config.ripple_hz * t_true)
    sigma = config.noise.get(column, 0.0)
    if sigma:
        y = y + rng.normal(0.0, sigma, y.size)
    return y


def _physical_values(message: DbcMessage, plant: Plant, config: RigConfig,
                     t_true: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
    n = t_true.size
    running = t_true >= 0.0
    values = {sig: _measured(plant, config, col, t_true, rng)
              for sig, col in SOURCES.get(message.name, {}).items()}
    name = message.name
    if name == "MCU_Status":
        values["MCU_State"] = np.where(running, MCU_RUNNING, MCU_READY)
    elif name == "MCU_Power":  # the MCU computes power from its own measurements
        values["DcPower"] = values["DcVoltage"] * values["DcCurrent"] / 1e3
    elif name == "VCU_Driver":  # vehicle speed from the measured output-shaft speed (sec 6)
        shaft = _measured(plant, config, "output_shaft_speed_rpm", t_true, rng)
        values["VehicleSpeed"] = shaft / RPM_PER_RAD_S * plant.rig_vehicle.wheel_radius_m * 3.6
    elif name == "VCU_Energy":
        values["EnergyMux"] = np.arange(n) % 2
    elif name == "DYNO_Shaft":
        values["DynoState"] = np.where(running, DYNO_ROAD_LOAD, DYNO_SPEED_CONTROL)
    elif name == "PSU_Status":
        values["SupplyPower"] = values["SupplyVoltage"] * values["SupplyCurrent"] / 1e3
        values["SupplyState"] = np.full(n, PSU_ON)
        values["SupplyVoltageSetpoint"] = np.full(n, config.supply_voltage_v)
        values["SupplyCurrentLimit"] = np.full(n, PSU_CURRENT_LIMIT_A)
    for sig in message.signals:  # rolling counters: +1 per frame sent
        if sig.name.endswith("Counter"):
            values[sig.name] = np.arange(n) % (1 << sig.length)
    return values


def _error_frames(config: RigConfig, total_s: float, rng: np.random.Generator):
    """Bus error frames at random times (a Poisson process of `error_frames_per_s`)."""
    n = int(rng.poisson(config.error_frames_per_s * total_s))
    tau = np.sort(rng.uniform(0.0, total_s, n))
    return (tau, np.zeros(n, np.uint32), np.full(n, FLAG_ERROR, np.uint8), np.zeros(n, np.uint8),
            np.zeros((n, 0), np.uint8))
