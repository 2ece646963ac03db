"""`rigval accel`: 0-100 km/h at full throttle with a chosen shift schedule (paper sec 5)."""

NAME = "accel"
HELP = "0-100 km/h time at full throttle with a shift schedule"
ORDER = 31


def add_arguments(parser) -> None:
    parser.add_argument("--schedule", metavar="NAME|FILE",
                        help="shift schedule: general, dynamic, economic, none (one gear) or a "
                        ".toml/.csv schedule file (default general; none for a one-gear vehicle)")
    parser.add_argument("--vehicle", metavar="FILE.toml", help="vehicle file (default: shipped C70GB)")
    parser.add_argument("--to", type=float, default=100.0, metavar="KMH", dest="end_kmh",
                        help="end speed (default 100 km/h)")
    parser.add_argument("--dt", type=float, default=0.01, metavar="S", help="time step (default 0.01 s)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from rigval.sims.accel import accel_time_s
    from rigval.sims.output import format_summary, summary_json

    result = accel_time_s(args.vehicle, args.schedule, end_kmh=args.end_kmh, dt_s=args.dt)
    print(summary_json(result) if args.json else format_summary(result))
    return 0
