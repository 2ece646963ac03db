"""`rigval export --to FMT`: a recording's raw frames into another tool's CAN log format
(python-can writers; MF4 through asammdf), written to a temporary file and renamed."""

import os
from pathlib import Path

import can

from rigval.acquisition.interchange.formats import FORMATS, format_of, losses
from rigval.acquisition.interchange.messages import quiet_python_can, to_messages
from rigval.acquisition.interchange.mf4_frames import write_mf4
from rigval.acquisition.raw_frames import FLAG_ERROR, FLAG_FD, FLAG_REMOTE, RawFrames
from rigval.acquisition.recording_reader import read_raw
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


def write_frames(path: str | Path, frames: RawFrames, key: str) -> None:
    """Write `frames` to `path` in format `key` (what the format cannot hold: `losses`)."""
    path = Path(path)
    if key == "mf4":
        write_mf4(path, frames)
        return
    if key == "trc":  # the TRC writer cannot write FD, error or remote frames
        frames = frames.take((frames.flags & (FLAG_FD | FLAG_ERROR | FLAG_REMOTE)) == 0)
    writer = _writer(path, key)
    try:
        with quiet_python_can():
            for lo in range(0, len(frames), BLOCK):
                for msg in to_messages(frames.take(slice(lo, lo + BLOCK))):
                    writer.on_message_received(msg)
    finally:
        writer.stop()


def export_raw(recording: str | Path, out: str | Path, to: str | None = None,
               bus: str | None = None, *, index=None) -> tuple[Path, list[str]]:
    """Export the raw frames of `recording` (one bus or all) to `out`; returns the path and
    what the format could not keep. `index`: the recording scanned already (`scan`)."""
    out = Path(out)
    key = format_of(out, to)
    if not out.parent.is_dir():
        raise RigvalError(f"output directory does not exist: {out.parent}")
    frames = read_raw(recording, bus, index=index)
    if len(frames) == 0:
        raise RigvalError(f"{recording}: no raw frames to export")
    part = out.with_name(out.name + ".part" + FORMATS[key].suffix)
    try:
        write_frames(part, frames, key)
        os.replace(part, out)
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    return out, losses(frames, key)
