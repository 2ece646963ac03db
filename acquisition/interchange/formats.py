"""What each CAN log format can hold (python-can 4.6 readers/writers, asammdf for MF4).

Round trips are lossless for what a format holds (tests/acquisition/test_import_export.py
runs the shared format suite with these flags); the rest is named in `losses()`, from a
`FrameTally` counted while the frames are written.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rigval.acquisition.raw_frames import FLAG_ERROR, FLAG_FD, FLAG_REMOTE, RawFrames
from rigval.base.errors import RigvalError


@dataclass(frozen=True)
class CanFormat:
    """One file format: its suffix and what survives a write + read."""

    name: str
    suffix: str
    fd: bool  # FD flag, BRS, ESI and up to 64 data bytes
    error_frames: bool  # error frames with their id and data
    remote_frames: bool
    channels: bool  # several buses (as channel numbers; names are not kept)
    timestamp_resolution_ns: int  # of the spacing; 1 = float seconds (~0.24 us at epoch)
    start_resolution_ns: int = 1  # of the absolute start (ASC's date header: 1 ms)


FORMATS = {
    "blf": CanFormat("Vector BLF", ".blf", True, True, True, True, 1),
    "asc": CanFormat("Vector ASC", ".asc", True, False, False, True, 1_000, 1_000_000),
    "log": CanFormat("candump -L log", ".log", True, False, False, True, 1_000),
    "csv": CanFormat("python-can CSV", ".csv", False, True, True, False, 1),
    "trc": CanFormat("PEAK TRC", ".trc", False, False, False, True, 1_000),
    "mf4": CanFormat("ASAM MDF 4 bus logging", ".mf4", True, True, True, True, 1),
}


def format_of(path: str | Path, given: str | None = None) -> str:
    """The format key of `given` or of the file's suffix; RigvalError for an unknown one."""
    key = (given or Path(path).suffix.lstrip(".")).lower()
    if key not in FORMATS:
        known = ", ".join(FORMATS)
        raise RigvalError(f"{path}: unknown CAN file format {key!r} (known: {known})")
    return key


@dataclass
class FrameTally:
    """What `losses` needs to know of the frames written, counted part by part (no frames
    kept): frames of each kind, frames with a device timestamp, the bus names."""

    fd: int = 0
    error: int = 0
    remote: int = 0
    device_timestamps: int = 0
    bus_names: list[str] = field(default_factory=list)

    def add(self, frames: RawFrames) -> None:
        self.fd += int(np.count_nonzero(frames.flags & FLAG_FD))
        self.error += int(np.count_nonzero(frames.flags & FLAG_ERROR))
        self.remote += int(np.count_nonzero(frames.flags & FLAG_REMOTE))
        dev = frames.device_timestamp_ns
        self.device_timestamps += 0 if dev is None else int(np.count_nonzero(dev >= 0))
        self.bus_names += [n for n in frames.bus_names if n not in self.bus_names]


def losses(tally: FrameTally, key: str) -> list[str]:
    """What writing the tallied frames as format `key` cannot keep, one phrase each."""
    f = FORMATS[key]
    out = []
    if tally.fd and not f.fd:
        out.append(f"{tally.fd} CAN FD frames lose their FD flags"
                   + (" and are left out" if key == "trc" else ""))
    if tally.error and not f.error_frames:
        out.append(f"{tally.error} error frames lose their id and data"
                   + (" and are left out" if key == "trc" else ""))
    if tally.remote and not f.remote_frames:
        out.append(f"{tally.remote} remote frames " + ("are left out" if key == "trc"
                                                       else "lose their DLC"))
    if tally.device_timestamps:  # none of these formats has a second time per frame
        out.append(f"{tally.device_timestamps} frames lose their device (interface) timestamp")
    if len(tally.bus_names) > 1 and not f.channels:
        out.append(f"{len(tally.bus_names)} buses are merged into one")
    if f.timestamp_resolution_ns > 1:
        out.append(f"timestamps are rounded to {f.timestamp_resolution_ns // 1000} us")
    if f.start_resolution_ns > 1:
        out.append(f"the start time is rounded to {f.start_resolution_ns // 1_000_000} ms")
    return out
