"""`rigval replay`: put a recording's frames back on a bus with their original spacing."""

NAME = "replay"
HELP = "replay a recording's raw frames onto a python-can bus (original spacing, --speed)"
ORDER = 20


def add_arguments(parser) -> None:
    parser.add_argument("recording", metavar="FILE.mcap")
    parser.add_argument("--interface", required=True, help="python-can interface: virtual, "
                        "udp_multicast (private net namespace only), socketcan, ...")
    parser.add_argument("--channel", required=True, help="bus channel")
    parser.add_argument("--speed", type=float, default=1.0, help="X times faster (default 1)")
    parser.add_argument("--loop", action="store_true", help="start over at the end, until "
                        "interrupted")
    parser.add_argument("--bus", metavar="NAME", help="only this bus of the recording")
    parser.add_argument("--no-error-frames", action="store_true",
                        help="leave out error frames (many interfaces cannot send them)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")


def run(args) -> int:
    import signal
    import sys
    import threading

    from rigval.acquisition.replay import load_for_replay, needs_fd, open_send_bus, send_frames

    frames = load_for_replay(args.recording, args.bus, not args.no_error_frames)
    if not args.speed > 0:
        from rigval.base.errors import RigvalError

        raise RigvalError(f"--speed must be > 0, got {args.speed}")
    bus = open_send_bus(args.interface, args.channel, fd=needs_fd(frames))
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        stats = send_frames(bus, frames, speed=args.speed, loop=args.loop, stop=stop,
                            status=not args.quiet, label="rigval replay")
    finally:
        bus.shutdown()
    sys.stderr.write(f"rigval replay: {stats.sent} frames sent ({stats.passes} pass(es)), "
                     f"{stats.skipped} refused by the interface"
                     + (f" (first: {stats.errors[0]})" if stats.errors else "")
                     + f", at most {stats.max_late_s * 1e3:.1f} ms late\n")
    return 0
