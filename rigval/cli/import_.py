"""`rigval import`: another tool's CAN log -> a rigval recording (DBC attached, decoded)."""

from rigval.cli import add_signal_map_option
from rigval.cli.log import add_session_file_options, session_files

NAME = "import"
HELP = "convert a CAN log (.log candump -L, .asc, .blf, .trc, .csv, .mf4) into a recording"
ORDER = 41


def add_arguments(parser) -> None:
    parser.add_argument("file", metavar="FILE", help="CAN log: .log (candump -L), .asc, "
                        ".blf, .trc, .csv (python-can) or .mf4")
    parser.add_argument("-o", "--out", required=True, metavar="OUT.mcap", help="recording")
    parser.add_argument("--dbc", action="append", default=[], metavar="FILE",
                        help="DBC to attach and decode with (repeatable; default: the "
                        "shipped rig.dbc; 'none': raw only)")
    parser.add_argument("--no-strict", action="store_true", help="accept DBCs cantools loads "
                        "with strict=False (overlapping signals, signals past the message end; "
                        "dlc-0 pseudo-messages and unused VAL_ entries dropped with a warning)")
    parser.add_argument("--bus", metavar="NAME", help="put every frame on this bus (default: "
                        "one bus per channel, can<N>)")
    parser.add_argument("--start-time", metavar="ISO",
                        help="start of a log with relative timestamps, e.g. "
                        "2026-01-01T10:00:00+00:00 (default: the file's time)")
    parser.add_argument("--no-decode", action="store_true", help="raw layer only")
    add_session_file_options(parser)
    add_signal_map_option(parser)


def run(args) -> int:
    import sys
    from datetime import datetime

    from rigval.acquisition.interchange.import_frames import import_file
    from rigval.acquisition.recording_format import check_bus_name, describe_undecodable
    from rigval.acquisition.signal_map import load_signal_map
    from rigval.base.errors import RigvalError

    start = None
    if args.start_time:
        try:
            start = datetime.fromisoformat(args.start_time)
        except ValueError:
            raise RigvalError(f"--start-time: not an ISO 8601 time: {args.start_time!r}"
                              ) from None
    if args.bus:
        check_bus_name(args.bus)
    meta: dict[str, str] = {}
    files = session_files(args, meta)
    dbcs = args.dbc or None
    if dbcs is not None and "none" in dbcs:
        if len(dbcs) > 1:
            raise RigvalError("--dbc none means no DBC: give it alone")
        dbcs = []
    result = import_file(args.file, args.out, dbcs, args.bus, start,
                         decode=not args.no_decode, strict=not args.no_strict, metadata=meta,
                         files=files, signal_map=load_signal_map(args.signal_map))
    frames = result.frames
    for warning in result.warnings:
        sys.stderr.write(f"rigval import: warning: {warning}\n")
    for bus, counts in result.undecodable.items():
        if counts:
            sys.stderr.write(f"rigval import: {describe_undecodable(bus, counts)}\n")
    sys.stderr.write(f"rigval import: {len(frames)} frames on {', '.join(frames.bus_names)} "
                     f"-> {result.path}\n")
    return 0
