"""`rigval import`: a CAN log of another tool -> a normal rigval recording (DBC attached,
decoded layer), read with python-can's readers (candump `-L` .log, .asc, .blf, .trc, .csv,
.mf4). Written to a temporary file and renamed, so a failure leaves nothing behind."""

import math
import os
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path

import can
import numpy as np

import rigval
from rigval.acquisition.dbc import load_dbc_text, load_dbc_texts, read_dbc_text, rig_dbc_path
from rigval.acquisition.interchange.formats import FORMATS, format_of
from rigval.acquisition.interchange.messages import from_messages, quiet_python_can
from rigval.acquisition.raw_frames import FLAG_ERROR, FLAG_EXTENDED, FLAG_REMOTE, RawFrames
from rigval.acquisition.recording_format import SessionFiles
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.acquisition.signal_map import SignalMap, resolve_signals, signal_map_attachment
from rigval.base.errors import RigvalError

BLOCK_FRAMES = 8192  # frames per raw block
EPOCH_2001_S = 978_307_200  # timestamps below this are relative (seconds since the start)


def read_can_file(path: str | Path, bus: str | None = None,
                  start_time: datetime | None = None) -> RawFrames:
    """All frames of a CAN log file; relative timestamps are put on `start_time` (default:
    the file's modification time minus the log's length, i.e. it ended when last written)."""
    path = Path(path)
    key = format_of(path)
    if not path.is_file():
        raise RigvalError(f"file not found: {path}")
    kwargs = {"relative_timestamp": False} if key == "asc" else {}
    try:
        with quiet_python_can():
            messages = list(can.LogReader(str(path), **kwargs))
    except Exception as exc:  # python-can readers raise many types for a foreign file
        text = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise RigvalError(f"{path}: not a readable {FORMATS[key].name} file ({text})") from None
    if not messages:
        raise RigvalError(f"{path}: no CAN frames found (is it a {FORMATS[key].name} file?)")
    if key == "trc":  # TRC numbers channels from 1, python-can's writer adds 1
        for msg in messages:
            if isinstance(msg.channel, int):
                msg.channel -= 1
    frames = from_messages(messages, bus)
    last_s = frames.timestamp_ns[-1] / 1e9
    if last_s < EPOCH_2001_S:  # relative times
        if start_time is None:
            base_ns = int(path.stat().st_mtime * 1e9) - int(frames.timestamp_ns[-1])
        else:
            base_ns = int(start_time.timestamp() * 1e9)
        frames.timestamp_ns = frames.timestamp_ns + base_ns
    return frames


def check_dbc_matches(frames: RawFrames, db, dbc_name: str, source: Path) -> None:
    """RigvalError when the DBC describes none of the file's data frames (wrong DBC), or a
    matching frame is shorter than its DBC message."""
    data = (frames.flags & (FLAG_ERROR | FLAG_REMOTE)) == 0
    ids = frames.arbitration_id[data]
    ext = (frames.flags[data] & FLAG_EXTENDED) != 0
    lengths = frames.length[data]
    matched = 0
    for message in db.messages:
        rows = (ids == message.frame_id) & (ext == message.is_extended_frame)
        if rows.any():
            matched += 1
            short = int(np.count_nonzero(lengths[rows] < message.length))
            if short:
                raise RigvalError(f"{dbc_name} does not match {source}: {short} frames of "
                                  f"{message.name} (0x{message.frame_id:x}) are shorter than "
                                  f"its {message.length} bytes")
    if matched == 0:
        raise RigvalError(f"{dbc_name} does not match {source}: none of its "
                          f"{len(db.messages)} messages is among the file's frame IDs")


def import_file(source: str | Path, out: str | Path, dbcs: list[str | Path] | None = None,
                bus: str | None = None, start_time: datetime | None = None,
                decode: bool = True, metadata: Mapping[str, str] | None = None,
                files: SessionFiles | None = None, signal_map: SignalMap | None = None
                ) -> tuple[Path, RawFrames]:
    """Convert `source` into the rigval recording `out` (default DBC: the shipped rig.dbc),
    with extra session `metadata`, the session's `files` attached (cycle, vehicle, ...) and
    `signal_map` checked against the DBCs and attached."""
    source, out = Path(source), Path(out)
    if not out.parent.is_dir():
        raise RigvalError(f"output directory does not exist: {out.parent}")
    frames = read_can_file(source, bus, start_time)
    texts = []
    for dbc in dbcs or [rig_dbc_path()]:
        text = read_dbc_text(dbc)
        check_dbc_matches(frames, load_dbc_text(text, str(dbc)), Path(dbc).name, source)
        texts.append((Path(dbc).name, text))
    if signal_map is not None:
        resolve_signals(dict.fromkeys(frames.bus_names, load_dbc_texts(texts)), signal_map)
    start = datetime.fromtimestamp(frames.timestamp_ns[0] / 1e9, UTC)
    meta = {"source_file": source.name, "source_format": format_of(source),
            "imported_by": f"rigval {rigval.__version__}",
            "start_time": start.isoformat(timespec="microseconds"),
            "rigval_version": rigval.__version__, **(metadata or {})}
    part = out.with_name(out.name + ".part")
    try:
        with RecordingWriter(part, chunk_s=math.inf) as writer:
            writer.add_session_metadata(meta, files)
            if signal_map is not None:
                writer.add_attachment(*signal_map_attachment(signal_map))
            for name in frames.bus_names:
                writer.add_bus(name, dbcs=texts, decode=decode,
                               config={"interface": f"import ({format_of(source)})",
                                       "channel": source.name})
            for index, name in enumerate(frames.bus_names):
                rows = np.flatnonzero(frames.bus == index)
                for lo in range(0, rows.size, BLOCK_FRAMES):
                    writer.write_bus_frames(name, frames.take(rows[lo:lo + BLOCK_FRAMES]))
        os.replace(part, out)
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    return out, frames
