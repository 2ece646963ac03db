"""The live virtual rig: its traffic sent paced on python-can buses as it is generated
(`send_traffic`), and the rig and the logger in one process on python-can's `virtual` bus:
nothing touches the network. Used by `rigval rig`, `rigval demo` and the tests that log a
live rig or a replay.
"""

import contextlib
import gc
import math
import queue
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import can

from rigval.acquisition.bus_load import SPEED_KEY
from rigval.acquisition.bus_receiver import BusReceiver
from rigval.acquisition.dbc import rig_dbc_path
from rigval.acquisition.logger import LoggingSession, SessionOptions
from rigval.acquisition.replay import SendStats, send_frames
from rigval.acquisition.rig_profile import BusConfig
from rigval.acquisition.virtual_rig.session import BUS_NAME, RigRun, session_metadata
from rigval.acquisition.virtual_rig.traffic import WINDOW_S, Traffic
from rigval.base.errors import RigvalError

DRAIN_TIMEOUT_S = 10.0
QUEUE_WINDOWS = 2  # windows generated ahead of each bus's sender: memory is a few windows
# Tracked allocations between two young-generation collections while frames stream (Python's
# default: 700). Each frame's python-can Message is a tracked object, freed by reference
# counting: at 700 a NEDC ran ~1,000 collections, 8 of them full (~0.8 s CPU of ~5 s).
LIVE_GC_THRESHOLD = 50_000


def send_traffic(buses: list[can.BusABC], traffic: Traffic, *, speed: float = 1.0,
                 stop: threading.Event | None = None, status: bool = False,
                 label: str = "virtual rig", window_s: float = WINDOW_S) -> SendStats:
    """Send `traffic` on `buses` (one per `traffic.bus_names`, or one for all), generated
    window by window (of `window_s` rig seconds), a paced sender thread per bus fed by a
    short queue: each window goes out through `send_frames`, started when its first frame
    is due, `(t - t_first) / speed` after the start, so the pacing does not drift across
    windows. `stop` ends it early."""
    if not (speed > 0 and math.isfinite(speed)):
        raise RigvalError(f"--speed must be > 0, got {speed}")
    if len(buses) not in (1, len(traffic.bus_names)):
        raise RigvalError(f"{len(buses)} buses for the traffic's {len(traffic.bus_names)}")
    stop = stop or threading.Event()
    feeds = [queue.Queue(maxsize=QUEUE_WINDOWS) for _ in buses]
    results = [SendStats() for _ in buses]
    crashed: list[BaseException] = []
    origin: dict[str, float] = {}  # the first frame's rig time and its wall-clock start

    def sender(i: int) -> None:
        while (part := feeds[i].get()) is not None:
            if stop.is_set():
                continue  # drain: the generator never blocks on a stopped sender
            try:
                due = origin["wall"] + (int(part.timestamp_ns[0]) - origin["ns"]) / 1e9 / speed
                while not stop.is_set() and (wait := due - time.perf_counter()) > 0:
                    time.sleep(min(wait, 0.05))
                done = send_frames(buses[i], part, speed=speed, stop=stop, label=label)
            except BaseException as exc:  # noqa: BLE001 - re-raised in the caller's thread
                crashed.append(exc)
                stop.set()
                continue
            results[i] = _summed([results[i], done])

    threads = [threading.Thread(target=sender, args=(i,), name=f"rig-send-{name}", daemon=True)
               for i, name in enumerate(traffic.bus_names[:len(buses)])]
    for t in threads:
        t.start()
    try:
        for window in traffic.windows(window_s):
            if stop.is_set():
                break
            if not origin:
                origin.update(ns=int(window.timestamp_ns[0]), wall=time.perf_counter())
            for i, feed in enumerate(feeds):
                part = window if len(feeds) == 1 else window.take(window.bus == i)
                if len(part):
                    feed.put(part)
            if status:
                _print_status(label, traffic, window)
    finally:
        for feed in feeds:
            feed.put(None)
        for t in threads:
            t.join()
    if status and sys.stderr.isatty():
        sys.stderr.write("\n")
    if crashed:
        raise crashed[0]
    return _summed(results, passes=1)


def _summed(parts: list[SendStats], passes: int = 0) -> SendStats:
    """Sends added up: frames sent and skipped, the latest a frame went out, 5 errors."""
    return SendStats(sent=sum(p.sent for p in parts), skipped=sum(p.skipped for p in parts),
                     passes=passes, max_late_s=max(p.max_late_s for p in parts),
                     errors=[e for p in parts for e in p.errors][:5])


def _print_status(label: str, traffic: Traffic, window) -> None:
    """How much rig time is generated, on one refreshed line on a terminal."""
    end = "\r" if sys.stderr.isatty() else "\n"
    rig_s = (int(window.timestamp_ns[-1]) - traffic.start_ns) / 1e9
    sys.stderr.write(f"{label}: {rig_s:8.1f} / {traffic.duration_s:.1f} s of rig time "
                     f"generated{end}")
    sys.stderr.flush()


def log_virtual(send: Callable[[can.BusABC], SendStats], out: Path, channel: str, *,
                metadata: dict[str, str] | None = None,
                files: dict[str, tuple[str, bytes]] | None = None, decode: bool = True,
                bus_name: str = BUS_NAME, preserve_timestamps: bool = False,
                dbc: Path | None = None, logger_failed: threading.Event | None = None
                ) -> tuple[list[Path], SendStats, int]:
    """Log `channel` of the virtual bus into `out` while `send(bus)` sends on it.

    Returns the files written, the sender's stats and the frames the logger received. A
    logger error (full disk) sets `logger_failed` (a sender watching it stops early) and is
    raised here, in the calling thread, as one RigvalError; a sender error is raised after
    the logger has stopped.
    """
    config = BusConfig(name=bus_name, interface="virtual", channel=channel, fd=True,
                       bitrate=500_000, data_bitrate=2_000_000, dbc=[dbc or rig_dbc_path()])
    receiver = BusReceiver(config, bus=can.Bus(interface="virtual", channel=channel))
    session = LoggingSession([config], SessionOptions(out=out, decode=decode,
                                                      metadata=dict(metadata or {}),
                                                      files=dict(files or {})),
                             receivers=[receiver], status=False)
    failed = logger_failed or threading.Event()
    crashed: list[BaseException] = []

    def log() -> None:
        try:
            session.run()
        except RigvalError:
            pass  # session.error has it
        except BaseException as exc:  # noqa: BLE001 - a bug: re-raised in the caller's thread
            crashed.append(exc)
        finally:
            if session.error or crashed:
                failed.set()

    worker = threading.Thread(target=log, name="demo-logger", daemon=True)
    with _fewer_collections():
        worker.start()
        sender = can.Bus(interface="virtual", channel=channel,
                         preserve_timestamps=preserve_timestamps)
        try:
            try:
                stats = send(sender)
            finally:
                sender.shutdown()
            deadline = time.monotonic() + DRAIN_TIMEOUT_S
            while (receiver.received < stats.sent and time.monotonic() < deadline
                   and not failed.is_set()):
                time.sleep(0.02)
        finally:  # a sender error too: the logger stops and closes its files
            session.stop()
            worker.join()
    if crashed:
        raise crashed[0]
    if session.error:
        raise RigvalError(f"logger: {session.error}")
    return session.files, stats, receiver.received


@contextlib.contextmanager
def _fewer_collections():
    """The cyclic garbage collector's young generation collected every LIVE_GC_THRESHOLD
    tracked allocations meanwhile (the older generations as before); restored after."""
    before = gc.get_threshold()
    gc.set_threshold(LIVE_GC_THRESHOLD, *before[1:])
    try:
        yield
    finally:
        gc.set_threshold(*before)


def log_rig_run(run: RigRun, out: Path, channel: str, speed: float, *, decode: bool = True,
                status: bool = False) -> tuple[list[Path], SendStats, int]:
    """Send a rig run live at `speed` (rig-time stamps kept; the session records the speed)
    and log it into `out`; a logger error stops the sending."""
    stop = threading.Event()
    return log_virtual(
        lambda bus: send_traffic([bus], run.traffic, speed=speed, status=status, stop=stop),
        out, channel, metadata={**session_metadata(run), SPEED_KEY: repr(float(speed))},
        files=run.files, decode=decode, preserve_timestamps=True, logger_failed=stop)
