"""python-can plug-in for rigval MCAP recordings (`.mcap`).

Registered in the entry-point groups `can.io.message_writer` / `can.io.message_reader`
(pyproject.toml), so `python -m can.logger -f run.mcap` and `python -m can.player run.mcap`
use it. Each `msg.channel` becomes a bus of the recording.
"""

import io
import os
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import can
from can.io.generic import BinaryIOMessageReader, BinaryIOMessageWriter

from rigval.acquisition.can_messages import messages_from_frames
from rigval.acquisition.dbc import read_dbc_text
from rigval.acquisition.recording_reader import read_raw
from rigval.acquisition.recording_writer import RecordingWriter

BLOCK_SECONDS = 0.1  # buffered messages are written at least this often while traffic flows
BLOCK_FRAMES = 65536  # Messages the reader builds at a time


def _bus_name(channel: Any) -> str:
    if channel is None or channel == "":
        return "can0"
    clean = "".join(c if c.isalnum() or c in "_-" else "_" for c in str(channel)).strip("_")
    return clean[:64] or "can0"


class McapCanWriter(BinaryIOMessageWriter):
    """Writes received Messages into a rigval MCAP recording: a path or an open binary file
    (written in order, so a pipe or a gzip stream will do) as `.file`, closed by `stop()`.

    Keyword arguments: `dbc` (path, optional: adds the decoded layer), `metadata` (dict).
    An MCAP recording is written whole, so `append=True` is refused rather than overwriting.
    """

    def __init__(self, file: str | os.PathLike | BinaryIO, dbc: str | None = None,
                 metadata: dict[str, str] | None = None, append: bool = False,
                 **kwargs: Any) -> None:
        if append:
            raise ValueError(f"{file}: McapCanWriter cannot append to an MCAP recording")
        super().__init__(file, mode="wb")
        self._writer = RecordingWriter(self.file)
        if metadata:
            self._writer.add_session_metadata(metadata)
        self._dbcs = [(Path(dbc).name, read_dbc_text(dbc))] if dbc else []
        self._pending: dict[str, list[can.Message]] = {}
        self._lock = threading.Lock()
        self._last_write = time.monotonic()

    def on_message_received(self, msg: can.Message) -> None:
        name = _bus_name(msg.channel)
        with self._lock:
            pending = self._pending.get(name)
            if pending is None:
                self._writer.add_bus(name, dbcs=self._dbcs, config={"channel": str(msg.channel)})
                pending = self._pending[name] = []
            pending.append(msg)
            if time.monotonic() - self._last_write >= BLOCK_SECONDS:
                self._write_pending()

    def _write_pending(self) -> None:
        for name, msgs in self._pending.items():
            if msgs:
                self._writer.write_messages(name, msgs)
                self._pending[name] = []
        self._last_write = time.monotonic()

    def file_size(self) -> int:
        return self._writer.bytes_written

    def stop(self) -> None:
        """Write what is buffered, finish the recording and close `.file` (again: no-op)."""
        with self._lock:
            self._write_pending()
            self._writer.close()
        super().stop()


class McapCanReader(BinaryIOMessageReader):
    """Iterates the raw frames of a rigval MCAP recording as python-can Messages, in time
    order (channel = bus name). `file`: a path or an open binary file (a seekable one is
    read from its start; a pipe or gzip stream is read into memory first), as `.file`,
    closed by `stop()`. A truncated file yields the frames of its complete chunks."""

    def __init__(self, file: str | os.PathLike | BinaryIO, bus: str | None = None,
                 **kwargs: Any) -> None:
        super().__init__(file, mode="rb")
        self._bus = bus
        self._source: BinaryIO | None = None

    def __iter__(self) -> Iterator[can.Message]:
        if self._source is None:
            self._source = _random_access(self.file)
        frames = read_raw(self._source, self._bus)
        for start in range(0, len(frames), BLOCK_FRAMES):
            yield from messages_from_frames(frames.take(slice(start, start + BLOCK_FRAMES)))

    def stop(self) -> None:
        """Close `.file` (calling it again is a no-op)."""
        self._source = None
        super().stop()


def _random_access(file: BinaryIO) -> BinaryIO:
    """`file` where seeking is cheap (an OS file or a BytesIO), else its remaining bytes in
    memory (a pipe, a gzip stream: the reader seeks to every chunk)."""
    if isinstance(file, io.BufferedReader | io.BufferedRandom | io.FileIO | io.BytesIO) and (
            file.seekable()):
        return file
    return io.BytesIO(file.read())
