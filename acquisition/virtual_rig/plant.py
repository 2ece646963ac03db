"""The rig's plant: the simulator run with the rig's controller, shift timing and shift
hysteresis, then the rig's own electrics (a 380 V supply, or a battery emulator following the
simulated pack; no battery), sensors-free "true" values on a 10 ms grid.

Streams: `Plant.chunks` turns the simulator's chunks (`iter_simulation`) into plant rows
chunk by chunk, so memory is a chunk whatever the session's length. Returns true physical
values on the simulator's timeline; noise, quantisation, the logger clock and the bus come
later (`rigval.acquisition.virtual_rig.traffic`).
"""

from collections.abc import Iterator
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
import pandas as pd

from rigval.acquisition.virtual_rig.config import RigConfig
from rigval.acquisition.virtual_rig.recursive_filter import lfilter
from rigval.base.constants import RPM_PER_RAD_S
from rigval.sims.battery import pack_ocv_v, pack_resistance_ohm
from rigval.sims.cycles import Cycle, load_cycle
from rigval.sims.shift_schedule import ShiftLine, ShiftSchedule, resolve_schedule
from rigval.sims.simulate import iter_simulation
from rigval.sims.vehicle import Battery, Vehicle, at_ambient, load_vehicle

NO_FEEDFORWARD_PREVIEW_S = 1e6  # the sim's feed-forward slope over 1e6 s is ~0: PI only
# The motor's winding temperature is the simulator's (rigval.sims.motor_thermal, coolant at
# the lab's ambient, RigConfig.ambient_temp_c); the inverter's: first-order, water-cooled
# at the same ambient (assumption).
INVERTER_THERMAL = (0.04, 120.0)  # K/W, s
INVERTER_LOSS_SHARE = 0.3  # assumption: share of the DC -> shaft loss in the inverter
SUPPLY_TEMP = (25.0, 0.0001)  # degC at no load, K/W of output power
# Steps simulated and turned into plant rows at a time: 5 min of rows (31 columns, ~8 MB),
# so the plant's memory is a chunk whatever the session's length.
CHUNK_STEPS = 30_000
COMPLETE_ROWS = 10  # rows marked "shift complete" from the row where the new gear engages
# The plant's columns: the simulator's, the shift marks, then the rig's drive, electrics
# and temperatures.
SIM_COLUMNS = ("time_s", "target_speed_kmh", "vehicle_speed_kmh", "accel_pedal_pct",
               "brake_pedal_pct", "gear", "motor_speed_rpm", "motor_torque_nm", "battery_temp_c",
               "motor_temp_c")
AFTER_MARKS = ("halfshaft_torque_nm", "output_shaft_speed_rpm", "dc_voltage_v", "dc_current_a",
               "dc_power_kw", "supply_voltage_v", "supply_current_a", "supply_power_kw",
               "supply_energy_kwh", "energy_used_kwh", "soc_pct", "distance_km",
               "range_estimate_km", "drive_loss_w", "inverter_temp_c", "supply_temp_c")


def rig_vehicle(vehicle: Vehicle, config: RigConfig) -> Vehicle:
    """The vehicle as the rig runs it: the VCU's driver tuning and the DCT's shift timing."""
    driver = replace(vehicle.driver, kp_per_s=config.driver_kp_per_s,
                     ki_per_s2=config.driver_ki_per_s2)
    if not config.driver_feedforward:
        driver = replace(driver, preview_s=NO_FEEDFORWARD_PREVIEW_S)
    transmission = replace(vehicle.transmission, shift_duration_s=config.shift_duration_s,
                           min_time_between_shifts_s=config.min_time_between_shifts_s)
    vehicle = at_ambient(vehicle, config.ambient_temp_c)
    battery = vehicle.battery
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


@dataclass
class Plant:
    """The rig's plant for a cycle: what makes it (the requested schedule and vehicle, and
    the rig's versions the plant runs) and its true values on the simulator timeline
    (10 ms rows), streamed by `chunks`; `frame` is them all at once (short runs, tests)."""

    cycle: Cycle
    schedule: ShiftSchedule
    vehicle: Vehicle
    rig_vehicle: Vehicle
    rig_schedule: ShiftSchedule
    config: RigConfig
    driven_cycle: Cycle | None = None  # the trace the rig's driver aims at; None: `cycle`

    def chunks(self, chunk_steps: int | None = None) -> Iterator[pd.DataFrame]:
        """The plant rows, simulated and computed `chunk_steps` steps at a time (default
        CHUNK_STEPS; memory: a chunk); joined they are the whole-trace plant, bit for bit."""
        config = self.config
        # the rig's 380 V supply has no SOC window: the plant drives the whole cycle, and the
        # analysis ends a range test where the rig SOC (from DC current) reaches the floor
        soc0_pct = min(config.soc0_pct, self.vehicle.battery.soc_max_pct)
        driven = self.cycle if self.driven_cycle is None else self.driven_cycle
        sim = iter_simulation(self.rig_vehicle, driven, self.rig_schedule,
                              dt_s=config.plant_dt_s, soc0_pct=soc0_pct,
                              end_at_soc_floor=False, chunk_steps=chunk_steps or CHUNK_STEPS)
        return _plant_rows(sim, self)

    @cached_property
    def frame(self) -> pd.DataFrame:
        """Every plant row in one frame (memory grows with the session: ~250 B a row)."""
        return pd.concat(list(self.chunks()), ignore_index=True)


def run_plant(cycle: Cycle | str, schedule: ShiftSchedule | str | None = None,
              vehicle: Vehicle | str | None = None, config: RigConfig | None = None) -> Plant:
    """The rig's plant on `cycle`: the sim's mechanics, the rig's electrics and SOC, its
    inputs checked now (RigvalError) and its rows computed as `Plant.chunks` streams them.
    `schedule` None: the vehicle's default (general; none for a one-gear vehicle)."""
    config = config or RigConfig()
    config.check()
    vehicle = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    cycle = cycle if isinstance(cycle, Cycle) else load_cycle(cycle)
    schedule = resolve_schedule(schedule, vehicle)
    plant = Plant(cycle, schedule, vehicle, rig_vehicle(vehicle, config),
                  rig_schedule(schedule, config), config)
    plant.chunks()  # checks the simulator's inputs; no step runs until a chunk is asked for
    return plant


def _plant_rows(sim: Iterator[pd.DataFrame | dict], plant: Plant) -> Iterator[pd.DataFrame]:
    """The simulator's chunks turned into plant rows, every running quantity carried from
    chunk to chunk (integrals, thermal filters) and the shift marks held back until the
    rows after them are known."""
    config, rig = plant.config, plant.rig_vehicle
    dt = config.plant_dt_s
    electrics = _Electrics(config, rig, dt)
    inverter = _FirstOrder(dt, *INVERTER_THERMAL)
    t0_s = float(plant.cycle.time_s[0])
    # the rows' own spacing, as the time column has it (a one-row run: 10 ms)
    row_dt = (dt + t0_s) - t0_s if round(plant.cycle.duration_s / dt) > 0 else 0.01
    marks = _ShiftMarks(max(int(round(rig.transmission.shift_duration_s / row_dt)), 1))
    for part in sim:
        if isinstance(part, dict):
            break  # the simulator's summary: the plant has its own figures
        rows = {name: part[name].to_numpy() for name in SIM_COLUMNS}
        if plant.driven_cycle is not None:  # the VCU shows the cycle's target, not the driver's
            rows["target_speed_kmh"] = plant.cycle.speed_at(rows["time_s"]) * 3.6
        _add_drive(rows, rig)
        electrics.add(rows, part)
        _add_temperatures(rows, inverter, config.ambient_temp_c)
        ready = marks.push(rows)
        if ready is not None:
            yield ready
    ready = marks.push(None)
    if ready is not None:
        yield ready


def _add_drive(rows: dict[str, np.ndarray], rig: Vehicle) -> None:
    """Half-shaft torque and output-shaft speed (the dyno's side of the transmission)."""
    tr = rig.transmission
    ratio = np.asarray(tr.ratios)[np.clip(rows["gear"], 1, tr.n_gears) - 1]
    torque = rows["motor_torque_nm"]
    eta = tr.efficiency
    rows["halfshaft_torque_nm"] = np.where(torque >= 0, torque * ratio * eta, torque * ratio / eta)
    v_mps = rows["vehicle_speed_kmh"] / 3.6
    rows["output_shaft_speed_rpm"] = v_mps / rig.wheel_radius_m * RPM_PER_RAD_S


class _ShiftMarks:
    """Target gear, shift phases and clutch states, rows held back until final: a gear
    change at row k (the sim engages the new gear at the end of the handover) marks rows
    k - steps .. k - 1 as shifting and k .. k + COMPLETE_ROWS - 1 as complete, so a row
    is final once `steps` rows after it are known; the COMPLETE_ROWS gears before the
    held rows are kept as context. Overlapping marks overwrite in the order of the
    changes, as over the whole trace."""

    def __init__(self, steps: int):
        self.steps = steps
        self.held: dict[str, np.ndarray] | None = None
        self.before = np.zeros(0, np.int64)  # the gears of the rows just before `held`
        self.first = 0  # row index of held's first row

    def push(self, rows: dict[str, np.ndarray] | None) -> pd.DataFrame | None:
        """Add rows (None: the end of the run); the rows now final, marked, if any."""
        if rows is not None:
            self.held = rows if self.held is None else {
                name: np.concatenate([self.held[name], rows[name]]) for name in self.held}
        if self.held is None:
            return None
        n_held = self.held["gear"].size
        ready = n_held if rows is None else max(n_held - self.steps, 0)
        if ready == 0:
            return None
        gear = np.concatenate([self.before, self.held["gear"]])
        base = self.first - self.before.size
        marked = _marks(gear, base, self.steps)
        lo, hi = self.before.size, self.before.size + ready
        out = {name: self.held[name][:ready] for name in SIM_COLUMNS}
        out.update({name: column[lo:hi] for name, column in marked.items()})
        out.update({name: self.held[name][:ready] for name in AFTER_MARKS})
        self.before = gear[max(hi - COMPLETE_ROWS, 0):hi]
        self.held = {name: column[ready:] for name, column in self.held.items()}
        self.first += ready
        return pd.DataFrame(out)


def _marks(gear: np.ndarray, base: int, steps: int) -> dict[str, np.ndarray]:
    """The shift marks of rows base .. base + gear.size - 1 from their gears: final for
    the rows with COMPLETE_ROWS rows before them and `steps` after (or the run's ends)."""
    target = gear.copy()
    phase = np.zeros(gear.size, np.int64)
    shifting = np.zeros(gear.size, np.int64)
    clutch1 = np.where(gear == 1, 2, 0)
    clutch2 = np.where(gear >= 2, 2, 0)
    for k in np.flatnonzero(np.diff(gear) != 0) + 1:
        lo = max(base + k - steps, 0) - base  # the shift began `steps` rows before
        mid = lo + (k - lo) // 2
        lo, mid = max(lo, 0), max(mid, 0)  # rows before `gear`'s first: not marked here
        target[lo:k] = gear[k]
        shifting[lo:k] = 1
        phase[lo:mid] = 1  # torque phase
        phase[mid:k] = 2  # inertia phase
        phase[k:k + COMPLETE_ROWS] = 3  # complete
        clutch1[lo:k] = 1
        clutch2[lo:k] = 1
    return {"target_gear": target, "shift_in_progress": shifting, "shift_phase": phase,
            "clutch1_state": clutch1, "clutch2_state": clutch2}


class _Electrics:
    """The DC supply: 380 V with droop, or a battery emulator (its voltage the simulated
    pack's OCV - I R at the pack's SOC and temperature, `emulator_source`). The inverter
    draws the sim's DC power from it, and the VCU counts the DC current into its simulated
    SOC (paper sec 6, coulomb form); the charge, energies and distance integrated across
    chunks."""

    def __init__(self, config: RigConfig, rig: Vehicle, dt: float):
        self.config, self.battery = config, rig.battery
        self.charge, self.supply, self.link, self.distance = (_RunningIntegral(dt)
                                                               for _ in range(4))

    def add(self, rows: dict[str, np.ndarray], f: pd.DataFrame) -> None:
        """Add a chunk's electrics to its `rows`, from the simulator's chunk `f`."""
        config, battery = self.config, self.battery
        p_w = f["dc_voltage_v"].to_numpy() * f["dc_current_a"].to_numpy()
        if config.supply_emulator:
            v0, r_source = emulator_source(f, battery, p_w < 0)
        else:
            v0, r_source = config.supply_voltage_v, config.supply_droop_ohm
        r = r_source + config.cable_resistance_ohm
        # V = V0 - R I and P = V I  ->  I = (V0 - sqrt(V0^2 - 4 R P)) / (2 R)
        disc = np.maximum(v0 * v0 - 4.0 * r * p_w, 0.0)
        current = (v0 - np.sqrt(disc)) / (2.0 * r) if np.all(r > 0) else p_w / v0
        supply_v = v0 - r_source * current  # ripple: added at each sample time
        link_v = supply_v - config.cable_resistance_ohm * current
        counted = np.where(current > 0, current, current * battery.charge_coulombic_efficiency)
        charge_ah = self.charge(counted) / 3600
        soc = config.soc0_pct - 100.0 * charge_ah / battery.capacity_ah
        power_link = link_v * current
        power_supply = supply_v * current
        rows["dc_voltage_v"] = link_v
        rows["dc_current_a"] = current
        rows["dc_power_kw"] = power_link / 1e3
        rows["supply_voltage_v"] = supply_v
        rows["supply_current_a"] = current
        rows["supply_power_kw"] = power_supply / 1e3
        rows["supply_energy_kwh"] = self.supply(power_supply) / 3.6e6
        rows["energy_used_kwh"] = self.link(power_link) / 3.6e6
        rows["soc_pct"] = soc
        rows["distance_km"] = self.distance(rows["vehicle_speed_kmh"] / 3.6) / 1e3
        used = config.soc0_pct - soc
        window = soc - battery.soc_min_pct
        with np.errstate(divide="ignore", invalid="ignore"):
            estimate = np.where(used > 0.05, rows["distance_km"] * window / used, 0.0)
        rows["range_estimate_km"] = np.clip(estimate, 0.0, 999.0)
        shaft_w = rows["motor_speed_rpm"] / RPM_PER_RAD_S * rows["motor_torque_nm"]
        rows["drive_loss_w"] = np.abs(power_link - shaft_w)


def emulator_source(sim: pd.DataFrame, battery: Battery, charging) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """A battery emulator's source: the simulated pack's OCV and resistance (V, ohm) at its
    SOC and cell temperature, row by row; the emulator's output is OCV - I R."""
    soc, temp = sim["soc_pct"].to_numpy(), sim["battery_temp_c"].to_numpy()
    return (pack_ocv_v(soc, battery, temp), pack_resistance_ohm(soc, battery, charging, temp))


class _RunningIntegral:
    """Trapezoidal running integral of a uniformly sampled rate from 0 at the first row,
    fed chunk by chunk: one sequential cumsum carried on, so the chunks give the whole
    trace's sums bit for bit."""

    def __init__(self, dt: float):
        self.dt = dt
        self.last_rate: float | None = None
        self.total = 0.0

    def __call__(self, rate: np.ndarray) -> np.ndarray:
        if rate.size == 0:
            return np.zeros(0)
        if self.last_rate is None:
            out = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * self.dt)])
        else:
            r = np.concatenate([[self.last_rate], rate])
            out = np.cumsum(np.concatenate([[self.total], 0.5 * (r[1:] + r[:-1]) * self.dt]))[1:]
        self.last_rate, self.total = rate[-1], out[-1]
        return out


class _FirstOrder:
    """Temperature rise of a first-order thermal model driven by a loss, from 0 K, fed
    chunk by chunk (the filter's state carried)."""

    def __init__(self, dt: float, k_per_w: float, tau_s: float):
        a = np.exp(-dt / tau_s)
        self.b, self.a = [k_per_w * (1.0 - a)], [1.0, -a]
        self.state = np.zeros(1)

    def __call__(self, loss_w: np.ndarray) -> np.ndarray:
        rise, self.state = lfilter(self.b, self.a, loss_w, zi=self.state)
        return rise


def _add_temperatures(rows: dict[str, np.ndarray], inverter: _FirstOrder,
                      coolant_c: float) -> None:
    """The inverter's temperature from its share of the drive loss; the supply's (the
    motor's winding temperature is the simulator's)."""
    loss = rows["drive_loss_w"]
    rows["inverter_temp_c"] = coolant_c + inverter(loss * INVERTER_LOSS_SHARE)
    rows["supply_temp_c"] = SUPPLY_TEMP[0] + SUPPLY_TEMP[1] * np.abs(
        rows["supply_power_kw"] * 1e3)
