"""Recording files of a session: naming and rotation by size or duration.

Follows the `logging.handlers.BaseRotatingHandler` contract (`should_rollover`,
`do_rollover`, `namer`). A block of frames always goes whole into one file and every bus's
sequence numbers continue across files, so nothing is lost or duplicated at a boundary.
File names sort in time order (UTC start time, then a 4-digit segment number). Every file's
session metadata names its `segment`, the file before it (`previous_file`) and the
`session_id` all files of the session share: `rigval.acquisition.session_files` reads a
session back from them.
"""

import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path

from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_format import (  # the session keys it writes
    PREVIOUS_FILE_KEY,
    SEGMENT_KEY,
    SESSION_ID_KEY,
    SessionFiles,
)
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.base.errors import RigvalError


def make_namer(out: Path, rotating: bool, start: datetime | None = None) -> Callable[[int], Path]:
    """Segment number (1, 2, ...) -> file path.

    `out` an existing directory (or a new path without suffix): DIR/rigval-<UTC start>-NNNN.mcap;
    a file name: that file, or <stem>-NNNN<suffix> when rotating.
    """
    start = start or datetime.now(UTC)
    stamp = start.strftime("%Y%m%dT%H%M%SZ")
    if out.is_dir() or (not out.exists() and not out.suffix):
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RigvalError(f"cannot create output directory {out}: {exc.strerror}") from None
        return lambda k: out / f"rigval-{stamp}-{k:04d}.mcap"
    if not out.parent.is_dir():
        raise RigvalError(f"output directory does not exist: {out.parent}")
    if rotating:
        return lambda k: out.with_name(f"{out.stem}-{k:04d}{out.suffix}")
    return lambda k: out


def rollover_due(rotate_bytes: int | None, rotate_s: float | None, bytes_written: int,
                 opened_s: float, now_s: float | None = None) -> bool:
    """True when the current file reached the size or the duration bound (either unset);
    times on one clock, `now_s` by default time.monotonic()."""
    if rotate_bytes and bytes_written >= rotate_bytes:
        return True
    now_s = time.monotonic() if now_s is None else now_s
    return bool(rotate_s and now_s - opened_s >= rotate_s)


class RotatingRecording:
    """The current RecordingWriter of a session, rolled over by size and/or duration.

    `clock` (default time.monotonic) times the duration bound: the virtual rig's direct
    path passes its rig time. `open_writer(path)` replaces the RecordingWriter (chunk_s and
    fsync then unused)."""

    def __init__(self, namer: Callable[[int], Path], buses: Sequence[dict],
                 metadata: Mapping[str, str], *, rotate_bytes: int | None = None,
                 rotate_s: float | None = None, chunk_s: float = 0.5, fsync: bool = False,
                 clock: Callable[[], float] = time.monotonic,
                 open_writer: Callable[[Path], RecordingWriter] | None = None,
                 files: SessionFiles | None = None):
        self.namer = namer
        self.buses = list(buses)  # dicts: name, dbcs, config, decode, strict
        self.metadata = dict(metadata)
        self.metadata.setdefault(SESSION_ID_KEY, uuid.uuid4().hex)
        self.session_files = dict(files or {})  # attached to every file (signal map, cycle, ...)
        self._clock = clock
        self._open_writer = open_writer or (
            lambda path: RecordingWriter(path, chunk_s=chunk_s, fsync=fsync))
        self.rotate_bytes = rotate_bytes
        self.rotate_s = rotate_s
        self.files: list[Path] = []
        self.writer: RecordingWriter | None = None
        self._sequences: dict[str, int] = {b["name"]: 0 for b in self.buses}
        self._opened = 0.0
        self._open_next()

    def _open_next(self) -> None:
        k = len(self.files) + 1
        path = self.namer(k)
        writer = self._open_writer(path)
        try:
            meta = dict(self.metadata)
            meta[SEGMENT_KEY] = str(k)
            if self.files:
                meta[PREVIOUS_FILE_KEY] = self.files[-1].name
            writer.add_session_metadata(meta, self.session_files)
            for bus in self.buses:
                writer.add_bus(bus["name"], dbcs=bus.get("dbcs", ()), config=bus.get("config"),
                               decode=bus.get("decode", True), strict=bus.get("strict", True),
                               first_sequence=self._sequences[bus["name"]])
        except Exception:
            writer.close()
            raise
        self.writer = writer
        self.files.append(path)
        self._opened = self._clock()

    def write(self, bus: str, frames: RawFrames, first_sequence: int) -> None:
        self.writer.write_bus_frames(bus, frames, first_sequence)
        self._sequences[bus] = first_sequence + len(frames)

    def tick(self) -> None:
        """Close chunks on the time bound."""
        self.writer.maybe_close_chunk()

    @property
    def bytes_written(self) -> int:
        return self.writer.bytes_written if self.writer else 0

    def should_rollover(self) -> bool:
        return rollover_due(self.rotate_bytes, self.rotate_s, self.bytes_written, self._opened,
                            self._clock())

    def do_rollover(self, stats: Mapping[str, Mapping[str, object]]) -> None:
        """Close the current file (with its bus statistics) and open the next one."""
        self.close(stats)
        self._open_next()

    def close(self, stats: Mapping[str, Mapping[str, object]]) -> None:
        if self.writer is None:
            return
        writer, self.writer = self.writer, None
        try:
            for bus, values in stats.items():
                writer.write_bus_stats(bus, values)
        finally:
            writer.close()

    def abandon(self) -> None:
        """After a write error: release the file without writing more."""
        if self.writer is not None:
            writer, self.writer = self.writer, None
            writer.close()
