"""Run-to-run variation of the virtual rig from physical causes (docs/virtual-rig.md,
"Run-to-run variation"): per seed, bounded draws of the lab ambient, the dyno's road-load
set coefficients, tyre warm-up, the driver and the supply's source resistance, applied to
the rig's plant only; the simulator's nominal vehicle and cycle stay deterministic.
"""

from dataclasses import asdict, dataclass, replace

import numpy as np

from rigval.acquisition.virtual_rig.plant import Plant, rig_vehicle
from rigval.acquisition.virtual_rig.recursive_filter import lfilter
from rigval.base.constants import KMH_PER_MPS
from rigval.sims.cycles import Cycle

SPAWN_KEY = (0x7A81,)  # this module's stream of a seed, independent of every other draw
# Uniform bounds of each cause (docs/virtual-rig.md, "Run-to-run variation").
BOUNDS = {
    "ambient_offset_c": (-2.0, 2.0),  # lab air around the session's ambient
    "rolling_resistance_scale": (0.96, 1.04),  # dyno's set coefficient A (F0) vs the target
    "drag_scale": (0.96, 1.04),  # dyno's set coefficient C (F2) vs the target
    "tyre_warmup_excess": (0.05, 0.15),  # cold tyre: rolling resistance x (1 + this) at 0 km
    "tyre_warmup_km": (3.0, 8.0),  # ... decaying as exp(-distance / this)
    "driver_gain_scale": (0.85, 1.2),  # the VCU driver's kp and ki x this
    "driver_delay_s": (0.1, 0.4),  # the driver follows the trace this late
    "pedal_wander_kmh": (0.03, 0.12),  # 1-sigma wander of the speed the driver aims at
    "supply_source_ohm": (0.01, 0.04),  # the DC supply's R_source: V = V0 - R_source I
}
PEDAL_WANDER_TAU_S = 10.0  # time constant of each of the wander's two lags (a foot's slow drift)
PEDAL_WANDER_CLIP = 2.0  # the wander is cut at 2 sigma: at most 0.24 km/h, inside J2951's band
PEDAL_FADE_MPS = 5.0  # the wander fades in from standstill to 18 km/h (no creeping at stops)
DRIVEN_DT_S = 0.1  # the trace the rig's driver aims at, sampled at 10 Hz (J2951's rate)


@dataclass(frozen=True)
class RigVariation:
    """One seed's draws (`draw_variation`), each within `BOUNDS`."""

    seed: int
    ambient_offset_c: float
    rolling_resistance_scale: float
    drag_scale: float
    tyre_warmup_excess: float
    tyre_warmup_km: float
    driver_gain_scale: float
    driver_delay_s: float
    pedal_wander_kmh: float
    supply_source_ohm: float

    def to_metadata(self) -> dict[str, str]:
        """Flat `variation.<name>` strings for the session metadata: what the run was."""
        return {f"variation.{k}": repr(v) if isinstance(v, float) else str(v)
                for k, v in asdict(self).items()}


def _stream(seed: int, part: int) -> np.random.Generator:
    """The generator of one part of a seed's variation (0: the draws, 1: the wander)."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(*SPAWN_KEY, part)))


def draw_variation(seed: int) -> RigVariation:
    """Seed `seed`'s variation: each cause drawn uniformly within its bounds."""
    rng = _stream(seed, 0)
    return RigVariation(int(seed), **{k: float(rng.uniform(*b)) for k, b in BOUNDS.items()})


def driven_cycle(cycle: Cycle, v: RigVariation, rolling_resistance: float) -> Cycle:
    """The trace the rig's driver aims at (same name and span): `cycle` late by the reaction
    delay plus the pedal wander (zero at standstill), with the tyre warm-up's extra rolling
    resistance as the grade of the same force where the car moves: m g f excess = m g sin(th),
    100 tan(th) = 100 f excess to 1e-6 at these sizes."""
    t0, t1 = float(cycle.time_s[0]), float(cycle.time_s[-1])
    n = int(round((t1 - t0) / DRIVEN_DT_S)) + 1
    t = np.minimum(t0 + np.arange(n) * DRIVEN_DT_S, t1)
    t[-1] = t1
    target = cycle.speed_at(t)
    late = cycle.speed_at(t - v.driver_delay_s)
    # two first-order lags in series (a smooth foot: no steps in the pedal), unit variance:
    # var of white through both is (1 + a^2) / (1 - a^2)^3
    a = np.exp(-DRIVEN_DT_S / PEDAL_WANDER_TAU_S)
    white = _stream(v.seed, 1).standard_normal(n) * np.sqrt((1.0 - a * a) ** 3 / (1.0 + a * a))
    wander = lfilter([1.0], [1.0, -2.0 * a, a * a], white) * v.pedal_wander_kmh / KMH_PER_MPS
    limit = PEDAL_WANDER_CLIP * v.pedal_wander_kmh / KMH_PER_MPS
    fade = np.clip(late / PEDAL_FADE_MPS, 0.0, 1.0)
    speed = np.maximum(late + fade * np.clip(wander, -limit, limit), 0.0)
    dist_km = np.concatenate([[0.0], np.cumsum(0.5 * (target[1:] + target[:-1]) * DRIVEN_DT_S)]) / 1e3
    warm = 100.0 * rolling_resistance * v.tyre_warmup_excess * np.exp(-dist_km / v.tyre_warmup_km)
    return Cycle(cycle.name, t, speed, cycle.grade_at(t) + np.where(speed > 0.0, warm, 0.0))


def vary_plant(plant: Plant, v: RigVariation) -> Plant:
    """`plant` as seed `v.seed`'s rig runs it: the dyno's road load and the driver's gains on
    its rig vehicle, the lab ambient and the supply's R_source on its config, the driven
    trace (`driven_cycle`); the nominal cycle, vehicle and schedule kept."""
    config = replace(plant.config, ambient_temp_c=plant.config.ambient_temp_c + v.ambient_offset_c,
                     supply_droop_ohm=v.supply_source_ohm)
    rig = rig_vehicle(plant.vehicle, config)
    rl, dr = rig.road_load, rig.driver
    rolling = rl.rolling_resistance * v.rolling_resistance_scale
    rig = replace(
        rig,
        road_load=replace(rl, rolling_resistance=rolling,
                          drag_coefficient=rl.drag_coefficient * v.drag_scale),
        driver=replace(dr, kp_per_s=dr.kp_per_s * v.driver_gain_scale,
                       ki_per_s2=dr.ki_per_s2 * v.driver_gain_scale))
    varied = replace(plant, rig_vehicle=rig, config=config,
                     driven_cycle=driven_cycle(plant.cycle, v, rolling))
    varied.chunks()  # checks the simulator's inputs, as run_plant does
    return varied
