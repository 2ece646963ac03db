"""The recording side of a logging session in a process of its own.

Writing costs the logger ~0.4 us/frame of Python under the GIL (raw blocks, the decoded
layer, chunk indexes) plus zstd; in the receiving process that time is taken from the
receive threads, and a GIL shared with the writer makes a receive thread wait for it. So
the session only converts frames to columns and pipes each block here, where a
`RotatingRecording` writes it. The process closes chunks on the time bound itself and, if
the logging process dies (SIGKILL), finishes the file with every block that reached it.
"""

import contextlib
import multiprocessing
import signal
import time
from collections.abc import Mapping, Sequence
from dataclasses import fields
from datetime import datetime
from pathlib import Path

import numpy as np

from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_format import SessionFiles
from rigval.acquisition.rotation import RotatingRecording, make_namer, rollover_due
from rigval.base.errors import RigvalError

START_TIMEOUT_S = 60.0  # a fresh interpreter (spawn) imports numpy, cantools and mcap
CLOSE_TIMEOUT_S = 120.0  # the backlog of a saturated multi-bus session still has to be written
TICK_S = 0.1  # how often an idle recording process checks the chunk time bound
# what is piped per block: every RawFrames column but the bus (one bus per block)
_COLUMNS = tuple(f.name for f in fields(RawFrames) if f.name not in ("bus", "bus_names"))


def _context():
    """fork where the platform has it (no re-import, ~10 ms), else spawn."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


class RecordingProcess:
    """A `RotatingRecording` (same methods) run by a child process; errors come back as
    RigvalError on the next call."""

    def __init__(self, out: Path, rotating: bool, start: datetime, buses: Sequence[dict],
                 metadata: Mapping[str, str], *, rotate_bytes: int | None = None,
                 rotate_s: float | None = None, chunk_s: float = 0.5,
                 fsync: bool = False, files: SessionFiles | None = None):
        self.rotate_bytes = rotate_bytes
        self.rotate_s = rotate_s
        self.files: list[Path] = []
        self.bytes_written = 0
        self._error: str | None = None
        self._closed = False
        ctx = _context()
        child_commands, self._commands = ctx.Pipe(duplex=False)  # (receiving end, sending end)
        self._status, child_status = ctx.Pipe(duplex=False)
        spec = {"out": Path(out), "rotating": rotating, "start": start, "buses": list(buses),
                "metadata": dict(metadata), "rotate_bytes": rotate_bytes,
                "rotate_s": rotate_s, "chunk_s": chunk_s, "fsync": fsync,
                "files": dict(files or {})}
        self._process = ctx.Process(
            target=_serve, args=(child_commands, child_status, spec,
                                 (self._commands, self._status)),
            name="rigval-recording", daemon=False)
        self._process.start()
        child_commands.close()  # the child's ends: EOF on either side when the other dies
        child_status.close()
        self._opened = time.monotonic()
        deadline = time.monotonic() + START_TIMEOUT_S
        while not self.files and self._error is None:
            if time.monotonic() > deadline or not self._process.is_alive():
                self._poll()
                if self.files or self._error:
                    break
                self._process.kill()
                raise RigvalError("the recording process did not start")
            self._poll(0.05)
        if self._error is not None:
            self._process.join(5)
            raise RigvalError(self._error)

    # -- status from the child -------------------------------------------------------------
    def _poll(self, timeout_s: float = 0.0) -> None:
        status = self._status
        try:
            while status.poll(timeout_s):
                timeout_s = 0.0
                kind, value = status.recv()
                if kind == "file":
                    self.files.append(Path(value))
                    self._opened = time.monotonic()
                elif kind == "bytes":
                    self.bytes_written = value
                elif kind == "error":
                    self._error = value
                elif kind == "closed":
                    self._closed = True
        except (EOFError, OSError):
            if not self._closed and self._error is None:
                self._process.join(1.0)
                self._error = (f"the recording process stopped (exit code "
                               f"{self._process.exitcode}); what it wrote stays readable")

    def _raise_error(self) -> None:
        self._poll()
        if self._error is not None:
            raise RigvalError(self._error)

    def _send(self, command: tuple) -> None:
        self._raise_error()
        try:
            self._commands.send(command)
        except OSError:
            self._poll(1.0)
            self._raise_error()
            raise RigvalError("the recording process is gone; what it wrote stays readable"
                              ) from None

    # -- the RotatingRecording interface ---------------------------------------------------
    def write(self, bus: str, frames: RawFrames, first_sequence: int) -> None:
        frames = frames.compact()  # its own bytes only, not a shared buffer's
        columns = tuple(getattr(frames, k) for k in _COLUMNS)
        self._send(("write", bus, first_sequence, columns))

    def tick(self) -> None:
        """The child closes chunks on its own clock; here only errors are collected."""
        self._raise_error()

    def should_rollover(self) -> bool:
        self._poll()
        return rollover_due(self.rotate_bytes, self.rotate_s, self.bytes_written, self._opened)

    def do_rollover(self, stats: Mapping[str, Mapping[str, object]]) -> None:
        """Close the current file (with `stats`) and open the next; waits for the new name,
        so `files` is current and the next rotation is timed from the new file."""
        count = len(self.files)
        self._send(("rollover", dict(stats)))
        deadline = time.monotonic() + CLOSE_TIMEOUT_S
        while len(self.files) == count and self._error is None and time.monotonic() < deadline:
            self._poll(0.05)
        self._raise_error()

    def close(self, stats: Mapping[str, Mapping[str, object]]) -> None:
        """Write the last blocks and `stats`, finish the file and wait for the process."""
        self._finish(("close", dict(stats)))
        self._raise_error()

    def abandon(self) -> None:
        """After an error: stop the process without writing more."""
        with contextlib.suppress(RigvalError):
            self._finish(("abandon",))

    def _finish(self, command: tuple) -> None:
        with contextlib.suppress(OSError):
            self._commands.send(command)
        self._commands.close()
        deadline = time.monotonic() + CLOSE_TIMEOUT_S
        while not self._closed and self._process.is_alive() and time.monotonic() < deadline:
            self._poll(0.1)
        self._poll()
        self._process.join(5)
        if self._process.is_alive():
            self._process.kill()
            self._error = self._error or "the recording process did not finish in time"


def _text(exc: BaseException) -> str:
    if isinstance(exc, RigvalError):
        return str(exc)
    return f"recording process: {type(exc).__name__}: {exc}"


def _serve(commands, status, spec: dict, parent_ends: tuple) -> None:
    """The child: run commands against one RotatingRecording until close, abandon or EOF."""
    for end in parent_ends:  # inherited by fork: closed, so the parent's death reads as EOF
        end.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # the logging process decides when to stop

    def report(kind: str, value: object) -> None:
        with contextlib.suppress(OSError):
            status.send((kind, value))

    try:
        recording = RotatingRecording(
            make_namer(spec["out"], spec["rotating"], spec["start"]), spec["buses"],
            spec["metadata"], rotate_bytes=spec["rotate_bytes"], rotate_s=spec["rotate_s"],
            chunk_s=spec["chunk_s"], fsync=spec["fsync"], files=spec["files"])
    except Exception as exc:  # noqa: BLE001 - every failure goes back as one line
        report("error", _text(exc))
        return
    report("file", str(recording.files[-1]))
    failed = False
    while True:
        try:
            command = commands.recv() if commands.poll(TICK_S) else ("tick",)
        except (EOFError, OSError):  # the logging process died: keep what reached us
            command = ("close", {})
        op = command[0]
        try:
            if op in ("close", "abandon"):
                if op == "close" and not failed:
                    recording.close(command[1])
                else:
                    recording.abandon()
                report("closed", None)
                return
            if failed:
                continue
            if op == "write":
                _, bus, first_sequence, columns = command
                frames = RawFrames(**dict(zip(_COLUMNS, columns, strict=True)),
                                   bus=np.zeros(columns[0].shape[0], np.uint16), bus_names=[bus])
                recording.write(bus, frames, first_sequence)
                report("bytes", recording.bytes_written)
            elif op == "rollover":
                recording.do_rollover(command[1])
                report("file", str(recording.files[-1]))
            recording.tick()
        except Exception as exc:  # noqa: BLE001 - a write error: stop writing, keep the file
            failed = True
            with contextlib.suppress(Exception):
                recording.abandon()
            report("error", _text(exc))

