"""A logging session: receive threads per bus, one writer loop, rotation, live status.

The writer loop wakes every `block_period_s`, drains each bus's queue into one raw block
and hands it to the recording (by default a `RecordingProcess`, which writes the raw and
decoded layers in a child process, off this process's GIL), rolls files over and prints the
status line. It stops on the duration, on `stop()` (SIGINT/SIGTERM from the CLI) or on a
write error, and always closes what it wrote.
"""

import socket
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

import rigval
from rigval.acquisition.bus_receiver import BusReceiver
from rigval.acquisition.can_messages import frames_from_messages
from rigval.acquisition.dbc import load_dbc_texts
from rigval.acquisition.raw_frames import FLAG_ERROR, RawFrames
from rigval.acquisition.recording_format import SessionFiles
from rigval.acquisition.recording_process import RecordingProcess
from rigval.acquisition.rig_profile import BusConfig
from rigval.acquisition.rotation import RotatingRecording, make_namer
from rigval.acquisition.signal_map import SignalMap, resolve_signals, signal_map_files
from rigval.base.errors import RigvalError


@dataclass
class SessionOptions:
    out: Path
    duration_s: float | None = None
    rotate_bytes: int | None = None
    rotate_s: float | None = None
    decode: bool = True
    metadata: dict[str, str] = field(default_factory=dict)
    files: SessionFiles = field(default_factory=dict)  # attached to every file (cycle, ...)
    chunk_s: float = 0.5
    block_period_s: float = 0.1
    max_queue: int = 2_000_000
    fsync: bool = False
    recording_process: bool = True  # write in a child process (False: in this process)
    signal_map: SignalMap | None = None  # attached to every file, checked against the DBCs


@dataclass
class _BusCounters:
    frames: int = 0  # written to files
    error_frames: int = 0
    file_frames: int = 0
    file_error_frames: int = 0
    file_lost_start: int = 0
    window_frames: int = 0


class LoggingSession:
    """Logs `buses` into MCAP files under `options.out`."""

    def __init__(self, buses: list[BusConfig], options: SessionOptions,
                 log: Callable[[str], None] | None = None,
                 receivers: list[BusReceiver] | None = None, status: bool = True,
                 block_sinks: list[Callable[[RawFrames], object]] | None = None):
        if not buses:
            raise RigvalError("no bus to log")
        self.buses = buses
        self.options = options
        self._log = log or (lambda text: sys.stderr.write(f"\n{text}\n"))
        self._status = status
        # called with every block after it is written (e.g. a live view's non-blocking push)
        self._block_sinks = list(block_sinks or [])
        self._status_period = 0.5 if sys.stderr.isatty() else 10.0
        self._stop = threading.Event()
        self.error: str | None = None
        dbc_warnings: list[str] = []
        dbcs = {b.name: b.dbc_texts(dbc_warnings) for b in buses}  # checked before any bus opens
        for warning in dbc_warnings:
            self._log(f"warning: {warning}")
        if options.signal_map is not None:
            resolve_signals({b: load_dbc_texts(t) for b, t in dbcs.items() if t},
                            options.signal_map)
        files = {**options.files, **signal_map_files(options.signal_map)}
        rotating = bool(options.rotate_bytes or options.rotate_s)
        start = datetime.now(UTC)
        namer = make_namer(Path(options.out), rotating, start)  # checks the output path
        self.receivers = receivers or self._open_receivers(buses)
        self.counters = {b.name: _BusCounters() for b in buses}
        meta = {"host": socket.gethostname(), "rigval_version": rigval.__version__,
                "start_time": start.isoformat(timespec="microseconds"),
                "buses": ",".join(b.name for b in buses)}
        meta.update(options.metadata)
        specs = [{"name": b.name, "dbcs": dbcs[b.name], "config": b.metadata(),
                  "decode": options.decode, "strict": b.strict} for b in buses]
        bounds = {"rotate_bytes": options.rotate_bytes, "rotate_s": options.rotate_s,
                  "chunk_s": options.chunk_s, "fsync": options.fsync, "files": files}
        try:  # before any receive thread starts: the recording process may be forked
            if options.recording_process:
                self.recording = RecordingProcess(Path(options.out), rotating, start, specs,
                                                  meta, **bounds)
            else:
                self.recording = RotatingRecording(namer, specs, meta, **bounds)
        except Exception:
            for r in self.receivers:
                r.stop(0.2)
            raise

    def _open_receivers(self, buses: list[BusConfig]) -> list[BusReceiver]:
        opened: list[BusReceiver] = []
        try:
            for b in buses:
                opened.append(BusReceiver(b, self.options.max_queue, self._log))
        except Exception:
            for r in opened:
                r.stop(0.2)
            raise
        return opened

    @property
    def files(self) -> list[Path]:
        return self.recording.files

    def stop(self) -> None:
        self._stop.set()

    def run(self) -> int:
        """Log until the duration passes or `stop()`; returns frames written."""
        opts = self.options
        started = time.monotonic()
        for r in self.receivers:
            r.start()
        last_status = started
        try:
            while True:
                stop = self._stop.wait(opts.block_period_s)
                now = time.monotonic()
                if opts.duration_s is not None and now - started >= opts.duration_s:
                    stop = True
                if stop:
                    for r in self.receivers:
                        r.stop()
                self._write_pending()
                if stop:
                    break
                if self.recording.should_rollover():
                    self.recording.do_rollover(self.file_stats())
                    self._reset_file_counters()
                else:
                    self.recording.tick()
                if self._status and now - last_status >= self._status_period:
                    self._print_status(now - last_status, now - started)
                    last_status = now
        except RigvalError as exc:
            self.error = str(exc)
            for r in self.receivers:
                r.stop(0.5)
            self.recording.abandon()
            raise
        self.recording.close(self.file_stats())
        if self._status:
            sys.stderr.write("\n")
        return sum(c.frames for c in self.counters.values())

    def _write_pending(self) -> None:
        for receiver in self.receivers:
            msgs, host_times, lost = receiver.drain()
            if not msgs:
                continue
            c = self.counters[receiver.name]
            frames = frames_from_messages(
                msgs, receiver.name,
                None if host_times is None else np.array(host_times, np.int64))
            # sequence of the first frame: frames taken so far plus frames lost so far
            first_sequence = c.frames + lost
            self.recording.write(receiver.name, frames, first_sequence)
            for sink in self._block_sinks:
                sink(frames)
            n = len(frames)
            errors = int(np.count_nonzero(frames.flags & FLAG_ERROR))
            c.frames += n
            c.file_frames += n
            c.window_frames += n
            c.error_frames += errors
            c.file_error_frames += errors

    def file_stats(self) -> dict[str, dict[str, object]]:
        """Statistics of the current file, per bus (its bus load comes from the file's own
        timeline: `rigval info`)."""
        out = {}
        for r in self.receivers:
            c = self.counters[r.name]
            out[r.name] = {
                "frames": c.file_frames, "error_frames": c.file_error_frames,
                "lost_frames": r.lost - c.file_lost_start,
                "reconnects": r.reconnects, "session_frames": c.frames,
                "session_lost_frames": r.lost, "received_frames": r.received,
                "connected": str(r.connected).lower(), "last_error": r.last_error,
            }
        return out

    def _reset_file_counters(self) -> None:
        for r in self.receivers:
            c = self.counters[r.name]
            c.file_frames = c.file_error_frames = 0
            c.file_lost_start = r.lost

    def _print_status(self, window_s: float, elapsed_s: float) -> None:
        parts = [f"{elapsed_s:7.1f} s"]
        for r in self.receivers:
            c = self.counters[r.name]
            state = "" if r.connected else " DOWN"
            parts.append(f"{r.name} {c.window_frames / window_s:8.0f} f/s lost {r.lost}{state}")
            c.window_frames = 0
        path = self.recording.files[-1]
        size = self.recording.bytes_written
        parts.append(f"{size / 1e6:7.1f} MB {path.name}")
        line = " | ".join(parts)
        if sys.stderr.isatty():
            sys.stderr.write("\r" + line)
        else:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()
