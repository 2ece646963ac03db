"""PNG figures like the paper's: Figs 1-6 (schedule construction) and 10-13 (cycle runs).

Every function writes one PNG with matplotlib's Agg backend and returns its path.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rigval.sims.dynamic_schedule import (  # noqa: E402
    acceleration_m_s2,
    dynamic_crossings,
    gear_max_speed_kmh,
    motor_speed_rpm,
)
from rigval.sims.economic_schedule import (  # noqa: E402
    economic_crossing,
    gear_efficiency,
    pair_torque_limit_nm,
)
from rigval.sims.motor import efficiency, efficiency_map, max_torque_nm  # noqa: E402
from rigval.sims.shift_schedule import ShiftSchedule  # noqa: E402
from rigval.sims.vehicle import Vehicle  # noqa: E402

DPI = 110
GEAR_STYLES = ("-", "-.", "--", ":")


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_acceleration_curves(vehicle: Vehicle, path, throttles=(1.0, 0.7, 0.3)) -> Path:
    """Fig 1: acceleration vs speed per gear and throttle, intersections marked A, B, C..."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    v = np.linspace(0.5, gear_max_speed_kmh(vehicle, 1), 600)
    for g in range(1, vehicle.transmission.n_gears + 1):
        vg = v[v <= gear_max_speed_kmh(vehicle, g)]
        for a in throttles:
            ax.plot(vg, acceleration_m_s2(vehicle, g, vg, a), GEAR_STYLES[(g - 1) % 4],
                    color=plt.cm.viridis(a * 0.85), label=f"gear {g}, {a:.0%}")
    for k, c in enumerate(c for c in dynamic_crossings(vehicle, throttles) if c.speed_kmh):
        acc = float(acceleration_m_s2(vehicle, c.pair, c.speed_kmh, c.key))
        ax.plot(c.speed_kmh, acc, "ko")
        ax.annotate(chr(65 + k), (c.speed_kmh, acc), textcoords="offset points", xytext=(5, 5))
    ax.set(xlabel="vehicle speed (km/h)", ylabel="acceleration (m/s²)",
           title="Fig 1: acceleration curves and dynamic shift points")
    ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return _save(fig, path)


def plot_schedule(schedule: ShiftSchedule, path, title: str | None = None,
                  before: ShiftSchedule | None = None) -> Path:
    """Figs 2, 5, 6: up-shift (solid) and down-shift (dash-dot) lines; `before` drawn faint."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, (up, dn) in enumerate(zip(schedule.upshift, schedule.downshift, strict=True)):
        col = f"C{k}"
        if before is not None:
            b = before.downshift[k]
            ax.plot(b.speed_kmh, np.array(b.throttle) * 100, "--", color="0.6",
                    label=f"{k + 1}←{k + 2} down, before adjustment")
        ax.plot(up.speed_kmh, np.array(up.throttle) * 100, "-", color=col, label=f"{k + 1}→{k + 2} up")
        ax.plot(dn.speed_kmh, np.array(dn.throttle) * 100, "-.", color=col,
                label=f"{k + 1}←{k + 2} down")
    ax.set(xlabel="vehicle speed (km/h)", ylabel="throttle in the engaged gear (%)", ylim=(0, 105),
           title=title or f"{schedule.name} shift schedule")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_efficiency_map(vehicle: Vehicle, path, pair: int = 1, t0_nm: float | None = None) -> Path:
    """Fig 3: motor efficiency over vehicle speed and output torque, both gears of a pair."""
    table = efficiency_map(vehicle.motor)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    t_top = vehicle.motor.peak_torque_nm * vehicle.transmission.ratios[pair - 1] \
        * vehicle.transmission.efficiency
    t0 = np.linspace(1.0, t_top, 160)
    for ax, g in zip(axes, (pair, pair + 1), strict=True):
        v = np.linspace(0.5, gear_max_speed_kmh(vehicle, g), 200)
        vv, tt = np.meshgrid(v, t0)
        eta = gear_efficiency(vehicle, g, vv, tt, table)
        cs = ax.contourf(vv, tt, eta, levels=[0.5, 0.7, 0.8, 0.85, 0.88, 0.9, 0.92, 0.94, 0.96, 1.0],
                         cmap="viridis")
        for gg, style in ((pair, "-"), (pair + 1, "-.")):
            vg = np.linspace(0.5, gear_max_speed_kmh(vehicle, gg), 300)
            env = max_torque_nm(motor_speed_rpm(vehicle, gg, vg), vehicle.motor) \
                * vehicle.transmission.ratios[gg - 1] * vehicle.transmission.efficiency
            ax.plot(vg, env, style, color="k", label=f"gear {gg} envelope")
        if t0_nm is not None:
            ax.axhline(t0_nm, color="r", lw=1, label=f"T0 = {t0_nm:.0f} Nm")
        ax.set(xlabel="vehicle speed (km/h)", title=f"gear {g}")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("transmission output torque (Nm)")
    fig.colorbar(cs, ax=axes, label="motor efficiency")
    fig.suptitle("Fig 3: motor efficiency in both gears")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_efficiency_along_torque(vehicle: Vehicle, path, t0_nm: float | None = None,
                                 pair: int = 1) -> Path:
    """Fig 4: efficiency along one output torque T0 in both gears, crossing A marked."""
    t0_nm = t0_nm if t0_nm is not None else 0.25 * pair_torque_limit_nm(vehicle, pair)
    table = efficiency_map(vehicle.motor)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    v = np.linspace(0.5, gear_max_speed_kmh(vehicle, pair), 500)
    for g, style in ((pair, "-"), (pair + 1, "-.")):
        ax.plot(v, gear_efficiency(vehicle, g, v, t0_nm, table), style, label=f"gear {g}")
    c = economic_crossing(vehicle, pair, t0_nm, table)
    if c.speed_kmh is not None:
        eta = float(gear_efficiency(vehicle, pair, c.speed_kmh, t0_nm, table))
        ax.plot(c.speed_kmh, eta, "ko")
        ax.annotate(f"A ({c.speed_kmh:.1f} km/h)", (c.speed_kmh, eta), textcoords="offset points",
                    xytext=(6, -14))
    else:
        ax.text(0.05, 0.05, f"no crossing: {c.reason}", transform=ax.transAxes, fontsize=8)
    ax.set(xlabel="vehicle speed (km/h)", ylabel="motor efficiency",
           title=f"Fig 4: efficiency along T0 = {t0_nm:.0f} Nm")
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path)


def plot_cycle_run(vehicle: Vehicle, frame, path, title: str) -> Path:
    """Figs 10-13: target/actual speed, engaged gear, motor operating points on the map."""
    fig = plt.figure(figsize=(12, 7))
    ax1 = fig.add_subplot(2, 2, (1, 2))
    t = frame["time_s"]
    ax1.plot(t, frame["target_speed_kmh"], "-", lw=1.2, label="target")
    ax1.plot(t, frame["vehicle_speed_kmh"], "--", lw=1, label="simulated")
    ax1.set(ylabel="speed (km/h)", title=title)
    ax1.legend(loc="upper left")
    ax1b = ax1.twinx()
    ax1b.plot(t, frame["gear"], color="C3", lw=0.8, alpha=0.7)
    ax1b.set(ylabel="gear", ylim=(0.5, vehicle.transmission.n_gears + 2.5))
    ax1.set_xlabel("time (s)")
    ax2 = fig.add_subplot(2, 2, 3)
    n = np.linspace(0, vehicle.motor.max_speed_rpm, 200)
    tq = np.linspace(-vehicle.motor.peak_torque_nm, vehicle.motor.peak_torque_nm, 200)
    nn, tt = np.meshgrid(n, tq)
    eta = efficiency(nn, tt, vehicle.motor, efficiency_map(vehicle.motor))
    env = max_torque_nm(nn, vehicle.motor)
    eta = np.where(np.abs(tt) <= env, eta, np.nan)
    cs = ax2.contourf(nn, tt, eta, levels=[0.5, 0.7, 0.8, 0.85, 0.88, 0.9, 0.92, 0.94, 0.96, 1.0],
                      cmap="viridis", alpha=0.8)
    fig.colorbar(cs, ax=ax2, label="efficiency")
    for g in range(1, vehicle.transmission.n_gears + 1):
        sel = frame["gear"] == g
        ax2.plot(frame["motor_speed_rpm"][sel], frame["motor_torque_nm"][sel], ".", ms=1.5,
                 color=f"C{g + 2}", label=f"gear {g}")
    ax2.set(xlabel="motor speed (rpm)", ylabel="motor torque (Nm)", title="operating points")
    ax2.legend(fontsize=8, markerscale=6)
    ax3 = fig.add_subplot(2, 2, 4)
    ax3.plot(t, frame["motor_speed_rpm"], lw=0.8, label="speed (rpm)")
    ax3.set(xlabel="time (s)", ylabel="motor speed (rpm)")
    ax3b = ax3.twinx()
    ax3b.plot(t, frame["motor_torque_nm"], color="C1", lw=0.8)
    ax3b.set_ylabel("motor torque (Nm)")
    ax3.set_title("motor speed and torque (Fig 17 style)")
    return _save(fig, path)


def paper_figures(vehicle: Vehicle, schedules: dict[str, ShiftSchedule], raw_economic,
                  out_dir, traces: dict | None = None) -> list[Path]:
    """All figures of the reproduction into out_dir; returns the written paths."""
    out = Path(out_dir)
    t0 = 0.25 * pair_torque_limit_nm(vehicle, 1)
    paths = [
        plot_acceleration_curves(vehicle, out / "fig01_acceleration_curves.png"),
        plot_schedule(schedules["dynamic"], out / "fig02_dynamic_schedule.png",
                      "Fig 2: dynamic up- and down-shift lines"),
        plot_efficiency_map(vehicle, out / "fig03_efficiency_map.png", t0_nm=t0),
        plot_efficiency_along_torque(vehicle, out / "fig04_efficiency_along_t0.png", t0),
        plot_schedule(raw_economic, out / "fig05_economic_schedule_raw.png",
                      "Fig 5: economic shift lines (points a and a')"),
        plot_schedule(schedules["economic"], out / "fig06_economic_schedule_adjusted.png",
                      "Fig 6: economic schedule after the eq (2) adjustment", before=raw_economic),
    ]
    if "general" in schedules:
        paths.append(plot_schedule(schedules["general"], out / "general_schedule.png",
                                   "general (baseline) schedule"))
    for k, (name, run) in enumerate((traces or {}).items()):
        paths.append(plot_cycle_run(vehicle, run.frame, out / f"fig{10 + k:02d}_{name}_economic.png",
                                    f"{name.upper()} with the economic schedule"))
    return paths
