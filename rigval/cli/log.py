"""`rigval log`: record one or several CAN buses into MCAP files."""

from rigval.cli import add_signal_map_option

NAME = "log"
HELP = "log CAN buses (any python-can interface) into MCAP recordings"
ORDER = 20


def add_arguments(parser) -> None:
    src = parser.add_argument_group("buses (a rig profile, or flags for one interface)")
    src.add_argument("--config", metavar="RIG.toml", help="rig profile listing the buses")
    src.add_argument("--interface", help="python-can interface: socketcan, pcan, vector, "
                     "virtual, udp_multicast, ...")
    src.add_argument("--channel", action="append", default=[],
                     help="channel; repeat for several buses on the same interface")
    src.add_argument("--bus-name", action="append", default=[],
                     help="name of each bus (default: from the channel)")
    src.add_argument("--bitrate", type=int, help="nominal bit rate, bit/s")
    src.add_argument("--fd", action="store_true", help="CAN FD")
    src.add_argument("--data-bitrate", type=int, help="CAN FD data-phase bit rate, bit/s")
    src.add_argument("--dbc", action="append", default=[],
                     help="DBC file for the decoded layer ('rig' = the shipped rig.dbc)")
    src.add_argument("--no-strict", action="store_true", help="accept DBCs cantools loads "
                     "with strict=False (overlapping signals, signals past the message end; "
                     "dlc-0 pseudo-messages and unused VAL_ entries dropped with a warning)")
    parser.add_argument("--out", required=True, metavar="DIR|FILE.mcap",
                        help="output directory (time-stamped names) or file")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    parser.add_argument("--rotate-mb", type=float, metavar="N", help="new file every N MB")
    parser.add_argument("--rotate-s", type=float, metavar="S", help="new file every S seconds")
    add_session_file_options(parser)
    parser.add_argument("--meta", action="append", default=[], metavar="KEY=VALUE",
                        help="session metadata (cycle, schedule, rig, operator, test, notes, "
                        "vehicle, speed=X for a sender running X times faster than real "
                        "time, ...; a cycle, vehicle or schedule file is attached); repeatable")
    parser.add_argument("--no-decode", action="store_true",
                        help="raw layer only (no decoded signal channels)")
    parser.add_argument("--chunk-s", type=float, default=0.5, metavar="S",
                        help="close chunks at least every S s: the most a crash loses "
                        "(default 0.5)")
    parser.add_argument("--fsync", action="store_true", help="fsync after every chunk")
    parser.add_argument("--quiet", action="store_true", help="no live status line")
    parser.add_argument("--rerun", nargs="?", const="", metavar="FILE.rrd",
                        help="live view of the decoded canonical signals: spawn a Rerun "
                        "viewer, or with FILE.rrd save the live stream there (the MCAP file "
                        "stays the lossless record; the view drops blocks when behind)")
    add_signal_map_option(parser)


def add_session_file_options(parser) -> None:
    """--cycle, --vehicle, --schedule: the session's simulation inputs (also for import)."""
    group = parser.add_argument_group("simulation inputs: names, or files attached to the "
                                      "recording so any machine can analyse it")
    for key, metavar in (("cycle", "NAME|FILE.csv"), ("vehicle", "FILE.toml"),
                         ("schedule", "NAME|FILE")):
        group.add_argument(f"--{key}", metavar=metavar, help=f"session metadata {key}")


def session_files(args, meta: dict[str, str]) -> dict[str, tuple[str, bytes]]:
    """Set `meta`'s cycle/vehicle/schedule from the options; return the files it names,
    checked and read (a vehicle's motor map too), for the recording to attach."""
    from rigval.sims.input_files import FILE_KINDS, input_files

    for key in FILE_KINDS:
        if getattr(args, key):
            meta[key] = getattr(args, key)
    return input_files(meta)


def parse_meta(items: list[str]) -> dict[str, str]:
    from rigval.base.errors import RigvalError

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise RigvalError(f"--meta expects KEY=VALUE, got {item!r}")
        out[key.strip()] = value
    return out


def _positive(value, flag: str):
    from rigval.base.errors import RigvalError

    if value is not None and value <= 0:
        raise RigvalError(f"{flag} must be > 0, got {value}")
    return value


def _live_view(target: str, buses, signal_map):
    """A rigval.acquisition.live_view.RerunLiveSink for the buses that have a DBC."""
    from rigval.acquisition.dbc import load_dbc_texts
    from rigval.acquisition.live_view import RerunLiveSink
    from rigval.base.errors import RigvalError

    dbs = {}
    for bus in buses:
        texts = bus.dbc_texts()
        if texts:
            dbs[bus.name] = load_dbc_texts(texts, strict=bus.strict)
    if not dbs:
        raise RigvalError("--rerun needs a DBC for at least one bus (--dbc or dbc = in the profile)")
    if target:
        return RerunLiveSink(dbs, rrd_path=target, signal_map=signal_map)
    return RerunLiveSink(dbs, spawn=True, signal_map=signal_map)


def run(args) -> int:
    import signal
    import sys
    from pathlib import Path

    from rigval.acquisition.logger import LoggingSession, SessionOptions
    from rigval.acquisition.rig_profile import buses_from_flags, load_profile
    from rigval.acquisition.signal_map import load_signal_map
    from rigval.base.errors import RigvalError

    meta, signal_map = {}, load_signal_map(args.signal_map)
    if args.config:
        if args.interface or args.channel:
            raise RigvalError("give either --config or --interface/--channel, not both")
        profile = load_profile(args.config)
        buses, meta = profile.buses, dict(profile.metadata)
        signal_map = signal_map or profile.signal_map  # --signal-map wins over [signals]
        if args.no_strict:  # overrides the profile's `strict` for every bus
            for bus in buses:
                bus.strict = False
    else:
        if not args.interface or not args.channel:
            raise RigvalError("say which buses to log: --config RIG.toml, or "
                              "--interface and --channel")
        buses = buses_from_flags(args.interface, args.channel, args.bitrate, args.fd,
                                 args.data_bitrate, args.dbc, args.bus_name,
                                 strict=not args.no_strict)
    meta.update(parse_meta(args.meta))
    files = session_files(args, meta)
    options = SessionOptions(
        out=Path(args.out), duration_s=_positive(args.duration, "--duration"),
        rotate_bytes=int(_positive(args.rotate_mb, "--rotate-mb") * 1e6) if args.rotate_mb
        else None,
        rotate_s=_positive(args.rotate_s, "--rotate-s"), decode=not args.no_decode,
        metadata=meta, files=files, chunk_s=_positive(args.chunk_s, "--chunk-s"), fsync=args.fsync,
        signal_map=signal_map)
    live = _live_view(args.rerun, buses, signal_map) if args.rerun is not None else None
    try:
        session = LoggingSession(buses, options, status=not args.quiet,
                                 block_sinks=[live.push] if live else None)
    except Exception:
        if live:
            live.close()
        raise

    def on_signal(signum, frame):
        session.stop()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        frames = session.run()
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if live:
            live.close()
    lost = sum(r.lost for r in session.receivers)
    names = ", ".join(str(p) for p in session.files)
    sys.stderr.write(f"rigval log: {frames} frames, {lost} lost, written to {names}\n")
    return 0
