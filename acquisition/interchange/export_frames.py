"""`rigval export --to FMT`: a recording's raw frames into another tool's CAN log format
(python-can writers; MF4 through asammdf), written to a temporary file and renamed."""

import itertools
import os
from collections.abc import Iterable
from pathlib import Path

import can

from rigval.acquisition.interchange.formats import FORMATS, FrameTally, format_of, losses
from rigval.acquisition.interchange.messages import quiet_python_can, to_messages
from rigval.acquisition.interchange.mf4_frames import write_mf4
from rigval.acquisition.raw_frames import FLAG_ERROR, FLAG_FD, FLAG_REMOTE, RawFrames
from rigval.acquisition.session_files import open_session
from rigval.base.errors import RigvalError

BLOCK = 65536  # Messages built at a time


class _ASCWriter(can.ASCWriter):
    """python-can 4.6's ASCWriter writes the header's milliseconds unpadded ("00.2" for
    2 ms, read back as 200 ms); CANoe and python-can's reader expect three digits."""

    def _format_header_datetime(self, dt) -> str:
        return dt.strftime(self.FORMAT_DATE.format(f"{dt.microsecond // 1000:03d}"))


def _writer(path: Path, key: str):
    if key == "blf":
        return can.BLFWriter(str(path))
    if key == "asc":
        return _ASCWriter(str(path))
    if key == "log":
        return can.CanutilsLogWriter(str(path))
    if key == "csv":
        return can.CSVWriter(str(path))
    return can.TRCWriter(str(path))


def write_frames(path: str | Path, frames: RawFrames | Iterable[RawFrames], key: str) -> None:
    """Write `frames` (or its time-sorted parts one after another, e.g. a session read
    block by block) to `path` in format `key`, a part at a time (what the format cannot
    hold: `losses`)."""
    path = Path(path)
    parts = [frames] if isinstance(frames, RawFrames) else frames
    if key == "mf4":
        write_mf4(path, parts)
        return
    writer = _writer(path, key)
    try:
        with quiet_python_can():
            for part in parts:
                if key == "trc":  # the TRC writer cannot write FD, error or remote frames
                    part = part.take((part.flags & (FLAG_FD | FLAG_ERROR | FLAG_REMOTE)) == 0)
                for lo in range(0, len(part), BLOCK):
                    for msg in to_messages(part.take(slice(lo, lo + BLOCK))):
                        writer.on_message_received(msg)
    finally:
        writer.stop()


def export_raw(recording, out: str | Path, to: str | None = None,
               bus: str | None = None) -> tuple[Path, list[str]]:
    """Export the raw frames (one bus or all) of `recording` - a file, a directory / the
    files of one session, or an opened `SessionFiles` - to `out`, read and written in time
    order a block or so at a time; returns the path and what the format could not keep."""
    out = Path(out)
    key = format_of(out, to)
    if not out.parent.is_dir():
        raise RigvalError(f"output directory does not exist: {out.parent}")
    session = open_session(recording)
    blocks = session.iter_frames(bus)
    first = next(blocks, None)
    if first is None:
        raise RigvalError(f"{session.label}: no raw frames to export")
    tally = FrameTally()

    def parts():
        for frames in itertools.chain([first], blocks):
            tally.add(frames)
            yield frames

    part = out.with_name(out.name + ".part" + FORMATS[key].suffix)
    try:
        write_frames(part, parts(), key)
        os.replace(part, out)
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    return out, losses(tally, key)
