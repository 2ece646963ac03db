"""`rigval export`: raw frames to other CAN log formats, or decoded signals to tables."""

from rigval.cli import add_signal_map_option

NAME = "export"
HELP = "export raw frames (blf, asc, log, csv, trc, mf4) or decoded signals (parquet, csv)"
ORDER = 41


def add_arguments(parser) -> None:
    parser.add_argument("recording", metavar="FILE.mcap")
    parser.add_argument("-o", "--out", required=True, metavar="OUT",
                        help="output file (format from --to or the suffix)")
    what = parser.add_mutually_exclusive_group()
    what.add_argument("--to", choices=("blf", "asc", "log", "csv", "trc", "mf4"),
                      help="raw frames in this format")
    what.add_argument("--signals", action="store_true",
                      help="decoded physical signals (OUT.parquet or OUT.csv)")
    parser.add_argument("--raster", type=float, metavar="S",
                        help="with --signals: resample onto an S-second raster, one column "
                        "per signal (default: long/tidy, one row per sample)")
    parser.add_argument("--names", choices=("dbc", "canonical"), default="dbc",
                        help="with --signals: Message.Signal (default) or canonical names")
    parser.add_argument("--bus", metavar="NAME", help="only this bus")
    add_signal_map_option(parser)


def run(args) -> int:
    import sys

    from rigval.base.errors import RigvalError

    if args.signals:
        from rigval.acquisition.signal_map import load_signal_map
        from rigval.analysis.export_signals import export_signals

        out, df = export_signals(args.recording, args.out, args.raster, args.names, args.bus,
                                 load_signal_map(args.signal_map))
        shape = (f"{len(df)} rows x {df.shape[1] - 1} signals" if args.raster
                 else f"{len(df)} samples of {df['signal'].nunique()} signals")
        sys.stderr.write(f"rigval export: {shape} -> {out}\n")
        return 0
    if args.raster is not None or args.signal_map:
        raise RigvalError("--raster and --signal-map apply to --signals only")
    from rigval.acquisition.interchange.export_frames import export_raw

    out, lost = export_raw(args.recording, args.out, args.to, args.bus)
    sys.stderr.write(f"rigval export: raw frames -> {out}\n")
    for item in lost:
        sys.stderr.write(f"rigval export: note: {item} (format limit)\n")
    return 0
