"""`rigval import`: a CAN log of another tool -> a normal rigval recording (DBC attached,
decoded layer), read with python-can's readers (candump `-L` .log, .asc, .blf, .trc, .csv,
.mf4). Every frame goes into the raw layer, whatever the DBC says. Written to a temporary
file and renamed, so a failure leaves nothing behind."""

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import can
import numpy as np

import rigval
from rigval.acquisition.dbc import load_dbc_text, load_dbc_texts, read_dbc_text, rig_dbc_path
from rigval.acquisition.interchange.formats import FORMATS, format_of
from rigval.acquisition.interchange.messages import from_messages, quiet_python_can
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_format import SessionFiles
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.acquisition.signal_decoder import data_frame_keys, message_keys
from rigval.acquisition.signal_map import SignalMap, resolve_signals, signal_map_files
from rigval.base.errors import RigvalError

BLOCK_FRAMES = 8192  # frames per raw block
EPOCH_2001_S = 978_307_200  # timestamps below this are relative (seconds since the start)
LAST_TIME_S = 2.0 ** 32  # 2106: later timestamps (and negative ones) are not times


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
    check_messages(path, messages)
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


def check_messages(path: Path, messages: list[can.Message]) -> None:
    """RigvalError naming the first frame a reader returned that no CAN bus carries: a
    timestamp that is no time (negative, NaN, after 2106), an ID outside 29 bits, more than
    64 data bytes."""
    n = len(messages)
    stamps = np.fromiter((m.timestamp for m in messages), np.float64, n)
    ids = np.fromiter((m.arbitration_id for m in messages), np.float64, n)
    sizes = np.fromiter((len(m.data or b"") for m in messages), np.int64, n)
    checks = ((~((stamps >= 0) & (stamps < LAST_TIME_S)),  # NaN too
               lambda m: f"timestamp {m.timestamp!r} is not a time between 1970 and 2106"),
              (~((ids >= 0) & (ids < 1 << 29)),
               lambda m: f"ID {m.arbitration_id} does not fit 29 bits"),
              (sizes > 64, lambda m: f"{len(m.data)} data bytes are more than 64"))
    for bad, why in checks:
        if bad.any():
            i = int(np.argmax(bad))
            raise RigvalError(f"{path}: frame {i + 1}: {why(messages[i])}")


@dataclass
class ImportResult:
    """What `import_file` wrote: the recording, every frame of the source, per bus the
    frames that do not fit their DBC message (DBC message -> count), and the warnings."""

    path: Path
    frames: RawFrames
    undecodable: dict[str, dict[str, int]]
    warnings: list[str]


def import_file(source: str | Path, out: str | Path, dbcs: list[str | Path] | None = None,
                bus: str | None = None, start_time: datetime | None = None,
                decode: bool = True, strict: bool = True,
                metadata: Mapping[str, str] | None = None, files: SessionFiles | None = None,
                signal_map: SignalMap | None = None) -> ImportResult:
    """Convert `source` into the rigval recording `out` with every frame in the raw layer,
    with extra session `metadata`, the session's `files` attached (cycle, vehicle, ...) and
    `signal_map` checked against the DBCs and attached.

    `dbcs` None: the shipped rig.dbc; []: raw only. A DBC matching none of the file's frame
    IDs is not attached (a warning); frames that do not fit their DBC message are counted
    (`signal_decoder.count_undecodable`), not refused."""
    source, out = Path(source), Path(out)
    if not out.parent.is_dir():
        raise RigvalError(f"output directory does not exist: {out.parent}")
    frames = read_can_file(source, bus, start_time)
    present = data_frame_keys(frames)
    texts, warnings = [], []
    for dbc in [rig_dbc_path()] if dbcs is None else dbcs:
        text = read_dbc_text(dbc)
        db = load_dbc_text(text, str(dbc), strict=strict, warnings=warnings)
        if any(key in present for key in message_keys(db)):
            texts.append((Path(dbc).name, text))
        else:
            warnings.append(f"{Path(dbc).name} matches none of the frame IDs of {source.name}"
                            ": not attached")
    if dbcs != [] and not texts:
        warnings.append(f"{source.name} imported raw only (no DBC matches it)")
    if signal_map is not None and texts:
        db = load_dbc_texts(texts, strict=strict)
        resolve_signals(dict.fromkeys(frames.bus_names, db), signal_map)
    start = datetime.fromtimestamp(frames.timestamp_ns[0] / 1e9, UTC)
    meta = {"source_file": source.name, "source_format": format_of(source),
            "imported_by": f"rigval {rigval.__version__}",
            "start_time": start.isoformat(timespec="microseconds"),
            "rigval_version": rigval.__version__, **(metadata or {})}
    part = out.with_name(out.name + ".part")
    try:
        with RecordingWriter(part, chunk_s=math.inf) as writer:
            writer.add_session_metadata(meta, {**(files or {}), **signal_map_files(signal_map)})
            for name in frames.bus_names:
                writer.add_bus(name, dbcs=texts, decode=decode, strict=strict,
                               config={"interface": f"import ({format_of(source)})",
                                       "channel": source.name})
            for index, name in enumerate(frames.bus_names):
                rows = np.flatnonzero(frames.bus == index)
                for lo in range(0, rows.size, BLOCK_FRAMES):
                    writer.write_bus_frames(name, frames.take(rows[lo:lo + BLOCK_FRAMES]))
            undecodable = {name: writer.undecodable_frames(name) for name in frames.bus_names}
        os.replace(part, out)
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    return ImportResult(out, frames, undecodable, warnings)
