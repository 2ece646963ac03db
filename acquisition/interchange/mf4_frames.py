"""MF4 (ASAM MDF 4.10 bus logging) written with asammdf, one call per frame kind and batch.

Same layout as python-can's `MF4Writer` (groups CAN_DataFrame, CAN_ErrorFrame,
CAN_RemoteFrame; bus channel numbers; times relative to the header start), so python-can's
MF4Reader and asammdf's `extract_bus_logging` read it - but built from numpy columns, not
one `extend` per frame (python-can's writer costs ~80 us a frame).
"""

from collections.abc import Iterable, Iterator
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from asammdf import MDF, Signal
from asammdf.blocks.v4_blocks import SourceInformation
from asammdf.blocks.v4_constants import BUS_TYPE_CAN, SOURCE_BUS

from rigval.acquisition.raw_frames import (
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_ESI,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
    RawFrames,
)

BATCH_FRAMES = 65536  # frames gathered before the groups are extended


def _dtype(group: str, with_data: bool) -> np.dtype:
    fields = [(f"{group}.BusChannel", "<u1"), (f"{group}.ID", "<u4"), (f"{group}.IDE", "<u1"),
              (f"{group}.DLC", "<u1"), (f"{group}.DataLength", "<u1")]
    if with_data:
        fields += [(f"{group}.DataBytes", "(64,)u1"), (f"{group}.Dir", "<u1"),
                   (f"{group}.EDL", "<u1"), (f"{group}.BRS", "<u1"), (f"{group}.ESI", "<u1")]
    else:
        fields += [(f"{group}.Dir", "<u1")]
    return np.dtype(fields)


def _samples(frames: RawFrames, rows: np.ndarray, group: str, with_data: bool) -> np.ndarray:
    out = np.zeros(rows.size, _dtype(group, with_data))
    flags = frames.flags[rows]
    out[f"{group}.BusChannel"] = frames.bus[rows]
    out[f"{group}.ID"] = frames.arbitration_id[rows]
    out[f"{group}.IDE"] = (flags & FLAG_EXTENDED) != 0
    out[f"{group}.DLC"] = frames.dlc[rows]
    out[f"{group}.DataLength"] = frames.length[rows]
    if with_data:
        width = min(frames.data.shape[1], 64)
        out[f"{group}.DataBytes"][:, :width] = frames.data[rows, :width]
        out[f"{group}.EDL"] = (flags & FLAG_FD) != 0
        out[f"{group}.BRS"] = (flags & FLAG_BRS) != 0
        out[f"{group}.ESI"] = (flags & FLAG_ESI) != 0
    return out


def write_mf4(path: str | Path, frames: RawFrames | Iterable[RawFrames]) -> None:
    """Write `frames` (or its time-sorted parts one after another) as an MF4 bus-logging
    file (channel number = bus index): each group is appended with the first batch of
    frames and extended by the next ones, so what is held is a batch, not the file."""
    parts = [frames] if isinstance(frames, RawFrames) else frames
    mdf = MDF(version="4.10")
    try:
        base_ns = None
        for batch in _batches(parts):
            if base_ns is None:
                start_ns = int(batch.timestamp_ns[0]) if len(batch) else 0
                mdf.header.start_time = datetime.fromtimestamp(start_ns // 1_000_000_000, UTC)
                base_ns = (start_ns // 1_000_000_000) * 1_000_000_000
            source = SourceInformation(source_type=SOURCE_BUS, bus_type=BUS_TYPE_CAN)
            err = (batch.flags & FLAG_ERROR) != 0
            rtr = ((batch.flags & FLAG_REMOTE) != 0) & ~err
            kinds = (("CAN_DataFrame", ~err & ~rtr, True), ("CAN_ErrorFrame", err, True),
                     ("CAN_RemoteFrame", rtr, False))
            for index, (group, mask, with_data) in enumerate(kinds):
                rows = np.flatnonzero(mask)
                t = (batch.timestamp_ns[rows] - base_ns) / 1e9
                samples = _samples(batch, rows, group, with_data)
                if len(mdf.groups) < len(kinds):
                    mdf.append(Signal(name=group, samples=samples, timestamps=t,
                                      source=source))
                elif rows.size:
                    mdf.extend(index, [(t, None), (samples, None)])
        mdf.save(str(path), overwrite=True, compression=2)
    finally:
        mdf.close()


def _batches(parts: Iterable[RawFrames]) -> Iterator[RawFrames]:
    """The parts joined into batches of about BATCH_FRAMES (a larger part stays whole)."""
    gathered: list[RawFrames] = []
    count = 0
    for part in parts:
        gathered.append(part)
        count += len(part)
        if count >= BATCH_FRAMES:
            yield gathered[0] if len(gathered) == 1 else RawFrames.concat(gathered)
            gathered, count = [], 0
    if gathered:
        yield gathered[0] if len(gathered) == 1 else RawFrames.concat(gathered)
