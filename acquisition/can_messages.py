"""Conversion between python-can `Message` objects and columnar `RawFrames`.

Used at the edges only (the logger's writer thread, the python-can plug-in, replay): one
pass of C-level attribute getters per column, no per-frame Python arithmetic.
"""

from collections.abc import Sequence

import can
import numpy as np

from acquisition.raw_frames import (
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_ESI,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
    RawFrames,
)

_FLAG_ATTRS = (
    ("is_extended_id", FLAG_EXTENDED), ("is_remote_frame", FLAG_REMOTE),
    ("is_error_frame", FLAG_ERROR), ("is_fd", FLAG_FD), ("bitrate_switch", FLAG_BRS),
    ("error_state_indicator", FLAG_ESI),
)


def frames_from_messages(messages: Sequence[can.Message], bus_name: str = "can0",
                         host_time_ns: np.ndarray | None = None) -> RawFrames:
    """Columns of `messages` (all of one bus).

    Timestamps: `msg.timestamp` (epoch seconds) unless `host_time_ns` is given; then those
    are the frame times and `msg.timestamp` is kept as the device timestamp. (List
    comprehensions over `__slots__` attributes are ~3x faster than `np.fromiter`.)
    """
    n = len(messages)
    stamps = np.array([m.timestamp for m in messages], np.float64)
    stamps_ns = np.round(stamps * 1e9).astype(np.int64)
    flags = np.array([m.is_extended_id for m in messages], np.uint8)
    for attr, bit in _FLAG_ATTRS[1:]:
        column = np.array([getattr(m, attr) for m in messages], np.bool_)
        if column.any():
            flags |= column.astype(np.uint8) * np.uint8(bit)
    datas = [m.data for m in messages]
    length = np.array([len(d) for d in datas], np.uint8)
    width = int(length.max()) if n else 0
    packed = np.frombuffer(b"".join(datas), np.uint8)
    if n and int(length.min()) == width:
        data = packed.reshape(n, width).copy()
    else:
        data = np.zeros((n, width), np.uint8)
        data[np.arange(width)[None, :] < length[:, None]] = packed
    return RawFrames(
        timestamp_ns=stamps_ns if host_time_ns is None else np.asarray(host_time_ns, np.int64),
        arbitration_id=np.array([m.arbitration_id for m in messages], np.uint32),
        flags=flags,
        dlc=np.array([m.dlc for m in messages], np.uint8),
        length=length,
        data=data,
        bus=np.zeros(n, np.uint16),
        bus_names=[bus_name],
        device_timestamp_ns=None if host_time_ns is None else stamps_ns,
    )


def messages_from_frames(frames: RawFrames) -> list[can.Message]:
    """python-can Messages of `frames` (channel = bus name, timestamp = epoch seconds)."""
    ts = (frames.timestamp_ns / 1e9).tolist()
    ids = frames.arbitration_id.tolist()
    flags = frames.flags.tolist()
    dlcs = frames.dlc.tolist()
    lengths = frames.length.tolist()
    buses = frames.bus.tolist()
    names = frames.bus_names or [""]
    out = []
    for i, f in enumerate(flags):
        out.append(can.Message(
            timestamp=ts[i], arbitration_id=ids[i], is_extended_id=bool(f & FLAG_EXTENDED),
            is_remote_frame=bool(f & FLAG_REMOTE), is_error_frame=bool(f & FLAG_ERROR),
            is_fd=bool(f & FLAG_FD), bitrate_switch=bool(f & FLAG_BRS),
            error_state_indicator=bool(f & FLAG_ESI), dlc=dlcs[i],
            data=frames.data[i, :lengths[i]].tobytes(), channel=names[buses[i]],
            is_rx=True, check=False,
        ))
    return out
