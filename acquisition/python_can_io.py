"""python-can plug-in for rigval MCAP recordings (`.mcap`).

Registered in the entry-point groups `can.io.message_writer` / `can.io.message_reader`
(pyproject.toml), so `python -m can.logger -f run.mcap` and `python -m can.player run.mcap`
use it. Each `msg.channel` becomes a bus of the recording.
"""

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import can
from can.io.generic import MessageReader, SizedMessageWriter

from rigval.acquisition.can_messages import messages_from_frames
from rigval.acquisition.dbc import read_dbc_text
from rigval.acquisition.recording_reader import read_raw
from rigval.acquisition.recording_writer import RecordingWriter

BLOCK_SECONDS = 0.1  # buffered messages are written at least this often while traffic flows


def _bus_name(channel: Any) -> str:
    if channel is None or channel == "":
        return "can0"
    clean = "".join(c if c.isalnum() or c in "_-" else "_" for c in str(channel)).strip("_")
    return clean[:64] or "can0"


class McapCanWriter(SizedMessageWriter):
    """Writes received Messages into a rigval MCAP recording.

    Keyword arguments: `dbc` (path, optional: adds the decoded layer), `metadata` (dict).
    """

    def __init__(self, file: Any, dbc: str | None = None,
                 metadata: dict[str, str] | None = None, **kwargs: Any) -> None:
        if not isinstance(file, str | Path):
            raise TypeError("McapCanWriter needs a file name")
        super().__init__(file, **kwargs)
        self._writer = RecordingWriter(Path(file))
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
        with self._lock:
            self._write_pending()
            self._writer.close()


class McapCanReader(MessageReader):
    """Iterates the raw frames of a rigval MCAP recording as python-can Messages, in time
    order (channel = bus name). A truncated file yields the frames of its complete chunks."""

    def __init__(self, file: Any, bus: str | None = None, **kwargs: Any) -> None:
        if not isinstance(file, str | Path):
            raise TypeError("McapCanReader needs a file name")
        super().__init__(file, **kwargs)
        self._path = Path(file)
        self._bus = bus

    def stop(self) -> None:
        """Nothing to release: the file is opened per iteration."""

    def __iter__(self) -> Iterator[can.Message]:
        frames = read_raw(self._path, self._bus)
        step = 65536
        for start in range(0, len(frames), step):
            yield from messages_from_frames(_slice(frames, start, start + step))


def _slice(frames, lo: int, hi: int):
    from rigval.acquisition.raw_frames import RawFrames

    dev = frames.device_timestamp_ns
    return RawFrames(frames.timestamp_ns[lo:hi], frames.arbitration_id[lo:hi],
                     frames.flags[lo:hi], frames.dlc[lo:hi], frames.length[lo:hi],
                     frames.data[lo:hi], frames.bus[lo:hi], frames.bus_names,
                     None if dev is None else dev[lo:hi])
