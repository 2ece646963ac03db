"""What each CAN log format can hold (python-can 4.6 readers/writers, asammdf for MF4).

Round trips are lossless for what a format holds (tests/acquisition/test_import_export.py
runs the shared format suite with these flags); the rest is named in `losses()`.
"""

from dataclasses import dataclass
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
IMPORT_SUFFIXES = {f.suffix: key for key, f in FORMATS.items()}


def format_of(path: str | Path, given: str | None = None) -> str:
    """The format key of `given` or of the file's suffix; RigvalError for an unknown one."""
    key = (given or Path(path).suffix.lstrip(".")).lower()
    if key not in FORMATS:
        known = ", ".join(FORMATS)
        raise RigvalError(f"{path}: unknown CAN file format {key!r} (known: {known})")
    return key


def losses(frames: RawFrames, key: str) -> list[str]:
    """What writing `frames` as format `key` cannot keep, one phrase each."""
    f = FORMATS[key]
    out = []
    n_fd = int(np.count_nonzero(frames.flags & FLAG_FD))
    n_err = int(np.count_nonzero(frames.flags & FLAG_ERROR))
    n_rtr = int(np.count_nonzero(frames.flags & FLAG_REMOTE))
    if n_fd and not f.fd:
        out.append(f"{n_fd} CAN FD frames lose their FD flags"
                   + (" and are left out" if key == "trc" else ""))
    if n_err and not f.error_frames:
        out.append(f"{n_err} error frames lose their id and data"
                   + (" and are left out" if key == "trc" else ""))
    if n_rtr and not f.remote_frames:
        out.append(f"{n_rtr} remote frames " + ("are left out" if key == "trc"
                                                 else "lose their DLC"))
    dev = frames.device_timestamp_ns
    n_dev = 0 if dev is None else int(np.count_nonzero(dev >= 0))
    if n_dev:  # none of these formats has a second time per frame
        out.append(f"{n_dev} frames lose their device (interface) timestamp")
    if len(frames.bus_names) > 1 and not f.channels:
        out.append(f"{len(frames.bus_names)} buses are merged into one")
    if f.timestamp_resolution_ns > 1:
        out.append(f"timestamps are rounded to {f.timestamp_resolution_ns // 1000} us")
    if f.start_resolution_ns > 1:
        out.append(f"the start time is rounded to {f.start_resolution_ns // 1_000_000} ms")
    return out
