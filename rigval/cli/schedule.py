"""`rigval schedule`: build a dynamic, economic or general shift schedule; save, plot, print."""

NAME = "schedule"
HELP = "compute a dynamic/economic/general shift schedule for a vehicle (save, plot, JSON)"
ORDER = 31

# the registry's names (rigval.sims.shift_schedule.resolve_schedule), listed here so that
# building the parser imports no schedule module; a test keeps the two equal
KINDS = ("dynamic", "economic", "general", "regen")


def add_arguments(parser) -> None:
    parser.add_argument("--kind", required=True, choices=KINDS,
                        help="dynamic (acceleration crossings), economic (efficiency crossings), "
                             "general (the paper's speed-only baseline) or regen (braking)")
    parser.add_argument("--vehicle", metavar="FILE.toml", help="vehicle file (default: shipped C70GB)")
    parser.add_argument("--out", metavar="FILE.toml|FILE.csv", help="save the schedule")
    parser.add_argument("--plot", metavar="FILE.png", help="draw the up/down-shift map")
    parser.add_argument("--json", action="store_true", help="print the schedule as JSON")


def run(args) -> int:
    import json
    from pathlib import Path

    from rigval.base.errors import RigvalError
    from rigval.sims.shift_schedule import resolve_schedule, save_schedule, to_dict
    from rigval.sims.vehicle import load_vehicle

    out = Path(args.out) if args.out else None
    if out is not None and out.suffix.lower() not in (".toml", ".csv"):
        raise RigvalError(f"--out {out}: use a .toml or .csv file name")
    plot = Path(args.plot) if args.plot else None
    if plot is not None and plot.suffix.lower() != ".png":
        raise RigvalError(f"--plot {plot}: use a .png file name")
    vehicle = load_vehicle(args.vehicle)
    schedule = resolve_schedule(args.kind, vehicle)
    if out is not None:
        save_schedule(schedule, out)
    if plot is not None:
        from rigval.sims.schedule_plots import plot_schedule

        plot_schedule(schedule, plot, before=_unadjusted(args.kind, vehicle))
    if args.json:
        print(json.dumps(to_dict(schedule), indent=2))
        return 0
    print(f"{schedule.name} schedule for {vehicle.name}: {schedule.notes}")
    for k, (up, dn) in enumerate(zip(schedule.upshift, schedule.downshift, strict=True)):
        for tag, ln in (("up  ", up), ("down", dn)):
            pts = ", ".join(f"{v:.1f}@{a:.0%}" for v, a in zip(ln.speed_kmh, ln.throttle, strict=True))
            print(f"  gears {k + 1}-{k + 2} {tag} (km/h@throttle): {pts}")
    for item in schedule.params.get("no_crossing", []):
        key = "throttle" if "throttle" in item else "output_torque_nm"
        print(f"  no point at {key} {item[key]:.3g}: {item['reason']}")
    for path in (out, plot):
        if path is not None:
            print(f"wrote {path}")
    return 0


def _unadjusted(kind: str, vehicle):
    """The economic schedule's down-shift points before eq (2) (Fig 5), drawn under its
    lines (Fig 6); None for the other kinds."""
    if kind != "economic":
        return None
    from rigval.sims.economic_schedule import economic_schedule

    return economic_schedule(vehicle, adjusted=False)
