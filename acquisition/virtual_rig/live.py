"""The virtual rig and the logger in one process on python-can's `virtual` bus: nothing
touches the network. Used by `rigval demo` and the tests that log a live rig or a replay.
"""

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
from rigval.base.errors import RigvalError

DRAIN_TIMEOUT_S = 10.0


def log_virtual(send: Callable[[can.BusABC], SendStats], out: Path, channel: str, *,
                metadata: dict[str, str] | None = None,
                files: dict[str, tuple[str, bytes]] | None = None, decode: bool = True,
                bus_name: str = BUS_NAME, preserve_timestamps: bool = False,
                dbc: Path | None = None, logger_failed: threading.Event | None = None
                ) -> tuple[list[Path], SendStats, int]:
    """Log `channel` of the virtual bus into `out` while `send(bus)` sends on it.

    Returns the files written, the sender's stats and the frames the logger received. A
    logger error (full disk) sets `logger_failed` (a sender watching it stops early) and is
    raised here, in the calling thread, as one RigvalError.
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
    worker.start()
    sender = can.Bus(interface="virtual", channel=channel,
                     preserve_timestamps=preserve_timestamps)
    try:
        stats = send(sender)
    finally:
        sender.shutdown()
    deadline = time.monotonic() + DRAIN_TIMEOUT_S
    while receiver.received < stats.sent and time.monotonic() < deadline and not failed.is_set():
        time.sleep(0.02)
    session.stop()
    worker.join()
    if crashed:
        raise crashed[0]
    if session.error:
        raise RigvalError(f"logger: {session.error}")
    return session.files, stats, receiver.received


def log_rig_run(run: RigRun, out: Path, channel: str, speed: float, *, decode: bool = True,
                status: bool = False) -> tuple[list[Path], SendStats, int]:
    """Send a rig run live at `speed` (rig-time stamps kept; the session records the speed)
    and log it into `out`; a logger error stops the sending."""
    stop = threading.Event()
    return log_virtual(
        lambda bus: send_frames(bus, run.traffic.frames, speed=speed, status=status,
                                label="virtual rig", stop=stop),
        out, channel, metadata={**session_metadata(run), SPEED_KEY: repr(float(speed))},
        files=run.files, decode=decode, preserve_timestamps=True, logger_failed=stop)
