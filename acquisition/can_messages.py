"""Conversion between python-can `Message` objects and columnar `RawFrames`.

Used at the edges only (the logger's writer thread, the python-can plug-in, replay): one
pass of C-level attribute getters per column, no per-frame Python arithmetic.
"""

from array import array
from collections.abc import Sequence

import can
import numpy as np

from rigval.acquisition.payload_bytes import PAD_BYTES, packed_starts
from rigval.acquisition.raw_frames import (
    FD_DLC_TO_LEN,
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_ESI,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
    RawFrames,
)


def frames_from_messages(messages: Sequence[can.Message], bus_name: str = "can0",
                         host_time_ns: np.ndarray | None = None) -> RawFrames:
    """Columns of `messages` (all of one bus).

    Timestamps: `msg.timestamp` (epoch seconds) unless `host_time_ns` is given; then those
    are the frame times and `msg.timestamp` is kept as the device timestamp. An FD frame's
    DLC code comes from its data length (python-can's `dlc` of FD is the length). This runs on
    the logger's writer thread under the GIL, so every column is one list comprehension
    over direct `__slots__` attribute loads (faster on CPython 3.11 than `getattr`,
    `operator.attrgetter` or `np.fromiter`; `array('I')` parses ints ~4x faster than
    `np.array`), and the five rare flags (and FD DLC codes) cost one pass unless
    some frame has one.
    """
    n = len(messages)
    stamps = np.array([m.timestamp for m in messages], np.float64)
    stamps_ns = np.round(stamps * 1e9).astype(np.int64)
    flags = np.frombuffer(bytes([m.is_extended_id for m in messages]), np.uint8)
    datas = [m.data for m in messages]
    length = np.frombuffer(bytes([len(d) for d in datas]), np.uint8)
    dlc = np.frombuffer(bytes([m.dlc for m in messages]), np.uint8)
    if True in [m.is_remote_frame or m.is_error_frame or m.is_fd or m.bitrate_switch
                or m.error_state_indicator for m in messages]:
        flags = flags | _bits([m.is_remote_frame for m in messages], FLAG_REMOTE)
        flags |= _bits([m.is_error_frame for m in messages], FLAG_ERROR)
        flags |= _bits([m.is_fd for m in messages], FLAG_FD)
        flags |= _bits([m.bitrate_switch for m in messages], FLAG_BRS)
        flags |= _bits([m.error_state_indicator for m in messages], FLAG_ESI)
        fd = (flags & FLAG_FD) != 0
        dlc = np.where(fd, np.searchsorted(FD_DLC_TO_LEN, length), dlc).astype(np.uint8)
    payload = np.frombuffer(b"".join(datas + [bytes(PAD_BYTES)]), np.uint8)
    return RawFrames(
        timestamp_ns=stamps_ns if host_time_ns is None else np.asarray(host_time_ns, np.int64),
        arbitration_id=np.frombuffer(array("I", [m.arbitration_id for m in messages]), np.uint32),
        flags=flags,
        dlc=dlc,
        length=length,
        payload=payload,
        offset=packed_starts(length),
        bus=np.zeros(n, np.uint16),
        bus_names=[bus_name],
        device_timestamp_ns=None if host_time_ns is None else stamps_ns,
    )


def _bits(column: list[bool], bit: int) -> np.ndarray:
    return np.frombuffer(bytes(column), np.uint8) * np.uint8(bit)


def messages_from_frames(frames: RawFrames, message_type: type[can.Message] = can.Message,
                         channels: list | None = None) -> list[can.Message]:
    """python-can Messages (of `message_type`) of `frames` (channel = `channels[i]`, by
    default the frame's bus name; timestamp = epoch seconds; `dlc` of an FD frame its data
    length: python-can's convention, checked by e.g. udp_multicast).

    Each Message's slots are set as `Message.__init__(..., check=False)` sets them (a
    remote frame's data empty, data a bytearray), without the keyword call, the columns
    zipped (no indexing per frame): half the time a frame (~1.1 vs ~2.3 us), which the live
    virtual rig pays per frame it sends."""
    flags = frames.flags
    columns = [((flags & bit) != 0).tolist() for bit in (FLAG_EXTENDED, FLAG_REMOTE, FLAG_ERROR,
                                                       FLAG_FD, FLAG_BRS, FLAG_ESI)]
    if channels is None:
        names = frames.bus_names or [""]
        channels = [names[b] for b in frames.bus.tolist()]
    blob = frames.packed().tobytes()
    datas = [bytearray(blob[start:start + n]) for start, n in zip(
        packed_starts(frames.length).tolist(), frames.length.tolist(), strict=True)]
    new = message_type.__new__
    out = []
    append = out.append
    for t, i, c, d, ext, remote, error, fd, brs, esi, data in zip(
            (frames.timestamp_ns / 1e9).tolist(), frames.arbitration_id.tolist(), channels,
            np.where(frames.is_fd, frames.length, frames.dlc).tolist(), *columns, datas,
            strict=True):
        m = new(message_type)
        m.timestamp, m.arbitration_id, m.channel, m.dlc = t, i, c, d
        m.is_extended_id, m.is_remote_frame, m.is_error_frame = ext, remote, error
        m.is_fd, m.bitrate_switch, m.error_state_indicator = fd, brs, esi
        m.is_rx = True
        m.data = bytearray() if remote else data
        append(m)
    return out
