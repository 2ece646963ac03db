"""Reading the raw layer of rigval MCAP recordings: raw blocks one at a time, or every frame
of a recording in time order as one `RawFrames`. Raw blocks live in their own chunks, so
chunks of the decoded layer are skipped unread. Scanning and the chunk reader are in
recording_index.py, the attachments (DBCs, session files) in attachments.py, the per-bus
tally in bus_tally.py; their public names are importable from here too.
"""

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from rigval.acquisition.attachments import bus_dbcs, read_attachments, read_bus_dbcs
from rigval.acquisition.mcap_chunks import ChunkRef
from rigval.acquisition.payload_bytes import PAD_BYTES, packed_starts
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_format import DecodedBlock, check_columns, parse_raw_block
from rigval.acquisition.recording_index import (
    RecordingIndex,
    bus_config,
    iter_chunk_messages,
    iter_chunks,
    read_bus_config,
    read_metadata,
    scan,
)
from rigval.base.errors import RigvalError

__all__ = ["RecordingIndex", "bus_config", "bus_dbcs", "frames_from_blocks", "iter_blocks",
           "iter_chunk_messages", "iter_chunks", "read_attachments", "read_blocks",
           "read_bus_config", "read_bus_dbcs", "read_chunk_frames", "read_metadata", "read_raw",
           "scan"]


def _raw_channel_ids(index: RecordingIndex, bus) -> dict[int, str]:
    raw = index.raw_channels()
    if bus is None:
        return raw
    wanted = {bus} if isinstance(bus, str) else set(bus)
    unknown = wanted - set(raw.values())
    if unknown:
        known = ", ".join(sorted(set(raw.values()))) or "none"
        raise RigvalError(f"{index.path}: no bus {sorted(unknown)[0]!r} (buses: {known})")
    return {cid: name for cid, name in raw.items() if name in wanted}


def iter_blocks(path: str | Path, bus: str | list[str] | None = None,
                index: RecordingIndex | None = None, chunks: list[ChunkRef] | None = None
                ) -> Iterator[DecodedBlock]:
    """The raw blocks (of `bus`, if given) one at a time in file order (of `chunks` only, in
    its order, if given): memory bounded by the chunks decompressed ahead."""
    index = index or scan(path)
    channels = _raw_channel_ids(index, bus)
    where = str(index.path)
    index.frames_read.update(dict.fromkeys(channels.values(), 0))
    for cid, _, payload in iter_chunk_messages(index, set(channels), chunks):
        block = DecodedBlock(bytes(payload), where)
        index.frames_read[channels[cid]] += block.length.size
        yield block


def read_blocks(path: str | Path, bus: str | list[str] | None = None,
                index: RecordingIndex | None = None) -> list[DecodedBlock]:
    """Every raw block (of `bus`, if given) in file order."""
    return list(iter_blocks(path, bus, index))


def read_raw(path: str | Path | BinaryIO, bus: str | list[str] | None = None, *,
             index: RecordingIndex | None = None) -> RawFrames:
    """All raw frames (of `bus`, if given) in time order, bus names in declaration order;
    `path` may be an open seekable binary file (see `scan`).

    Blocks are parsed straight into per-column byte lists (no numpy work per block), each
    column is joined once and viewed with `np.frombuffer`."""
    index = index or scan(path)
    channels = _raw_channel_ids(index, bus)
    bus_names = _bus_order(index, set(channels.values()))
    lookup = {name: i for i, name in enumerate(bus_names)}
    where = str(index.path)
    blocks, bus_of_block = [], []
    for cid, _, payload in iter_chunk_messages(index, set(channels)):
        blocks.append(_checked_block(payload, where))
        bus_of_block.append(lookup[channels[cid]])
    counts = np.array([b.frame_count for b in blocks], np.int64)
    per_bus = np.bincount(np.array(bus_of_block, np.int64), counts, len(bus_names))
    index.frames_read.update({name: int(n) for name, n in zip(bus_names, per_bus, strict=True)})
    return _joined_frames(blocks, bus_of_block, bus_names, where)


def read_chunk_frames(index: RecordingIndex, bus: str | list[str] | None, ref: ChunkRef,
                      bus_names: list[str]) -> tuple[RawFrames, np.ndarray]:
    """One chunk's raw frames (of `bus`, if given) sorted by time (stable), bus indices into
    `bus_names` (by each block's bus), and the first frame time of each of its non-empty
    blocks; adds the frames read to `index.frames_read`. Columns are joined once per
    chunk, as `read_raw` does for a file."""
    channels = _raw_channel_ids(index, bus)
    lookup = {name: i for i, name in enumerate(bus_names)}
    where = str(index.path)
    blocks, bus_of_block = [], []
    for cid, _, payload in iter_chunk_messages(index, set(channels), [ref]):
        block = _checked_block(payload, where)
        index.frames_read[channels[cid]] = (index.frames_read.get(channels[cid], 0)
                                            + block.frame_count)
        if block.frame_count:
            blocks.append(block)
            bus_of_block.append(lookup[block.bus])
    first_ns = np.array([b.first_timestamp_ns for b in blocks], np.int64)
    return _joined_frames(blocks, bus_of_block, bus_names, where), first_ns


def _checked_block(payload, where: str):
    """A raw-layer payload parsed, its columns checked (RigvalError otherwise)."""
    block = parse_raw_block(payload, where)
    check_columns(block, where)
    return block


def _joined_frames(blocks: list, bus_of_block: list[int], bus_names: list[str],
                   where: str) -> RawFrames:
    """RawFrames sorted by time (stable) from parsed raw blocks in reading order, each
    column joined once."""
    counts = np.array([b.frame_count for b in blocks], np.int64)
    length = _joined(blocks, "length", np.uint8)
    packed = np.frombuffer(b"".join([b.data for b in blocks] + [bytes(PAD_BYTES)]), np.uint8)
    total = np.concatenate([[0], np.cumsum(length, dtype=np.int64)])
    edges = np.concatenate([[0], np.cumsum(counts)])
    if not np.array_equal(np.diff(total[edges]), [len(b.data) for b in blocks]):
        raise RigvalError(f"{where}: raw block with inconsistent column sizes")
    if all(len(b.timestamp_delta_ns) == 4 * b.frame_count for b in blocks):
        deltas = _joined(blocks, "timestamp_delta_ns", "<i4")
    else:  # some block needed int64 deltas: widen the others
        deltas = np.concatenate([np.frombuffer(b.timestamp_delta_ns, "<i4" if len(
            b.timestamp_delta_ns) == 4 * b.frame_count else "<i8").astype(np.int64)
            for b in blocks] or [np.zeros(0, np.int64)])
    dev = None
    if any(b.device_timestamp_ns for b in blocks):
        none = b"\xff" * 8
        dev = np.frombuffer(b"".join(b.device_timestamp_ns or none * b.frame_count
                                     for b in blocks), "<i8")
    columns = _Columns(
        counts=counts,
        first_ts=np.array([b.first_timestamp_ns for b in blocks], np.int64),
        bus=np.array(bus_of_block, np.uint16),
        deltas=deltas, ids=_joined(blocks, "arbitration_id", "<u4"),
        flags=_joined(blocks, "flags", np.uint8), dlc=_joined(blocks, "dlc", np.uint8),
        length=length, packed=packed, dev=dev)
    return _assemble(columns, bus_names)


def _joined(blocks: list, name: str, dtype) -> np.ndarray:
    return np.frombuffer(b"".join([getattr(b, name) for b in blocks]), dtype)


def _bus_order(index: RecordingIndex, names: set[str]) -> list[str]:
    ordered = [n for n in index.raw_channels().values() if n in names]
    return list(dict.fromkeys(ordered))


@dataclass
class _Columns:
    """Columns of many raw blocks, concatenated in file order."""

    counts: np.ndarray  # frames per block
    first_ts: np.ndarray
    bus: np.ndarray  # bus index per block
    deltas: np.ndarray  # per frame, int32 or int64
    ids: np.ndarray
    flags: np.ndarray
    dlc: np.ndarray
    length: np.ndarray
    packed: np.ndarray  # every frame's bytes, then PAD_BYTES zeros
    dev: np.ndarray | None


def frames_from_blocks(blocks: list[DecodedBlock], bus_names: list[str]) -> RawFrames:
    """Concatenate decoded raw blocks into one RawFrames sorted by time (stable)."""
    lookup = {name: i for i, name in enumerate(bus_names)}

    def cat(arrays, dtype):
        return np.concatenate(arrays) if arrays else np.zeros(0, dtype)

    dev = None
    if any(b.device_timestamp_ns is not None for b in blocks):
        dev = cat([b.device_timestamp_ns if b.device_timestamp_ns is not None
                   else np.full(b.length.size, -1, np.int64) for b in blocks], np.int64)
    columns = _Columns(
        counts=np.array([b.length.size for b in blocks], np.int64),
        first_ts=np.array([b.first_timestamp_ns for b in blocks], np.int64),
        bus=np.array([lookup[b.bus] for b in blocks], np.uint16),
        deltas=cat([b.timestamp_delta_ns.astype(np.int64, copy=False) for b in blocks],
                   np.int64),
        ids=cat([b.arbitration_id for b in blocks], np.uint32),
        flags=cat([b.flags for b in blocks], np.uint8),
        dlc=cat([b.dlc for b in blocks], np.uint8),
        length=cat([b.length for b in blocks], np.uint8),
        packed=np.concatenate([b.packed_data for b in blocks] + [np.zeros(PAD_BYTES, np.uint8)]),
        dev=dev)
    return _assemble(columns, bus_names)


def _assemble(c: _Columns, bus_names: list[str]) -> RawFrames:
    """RawFrames sorted by time from concatenated block columns. The joined payload bytes
    (`c.packed`) are the frames' buffer as they are: sorting moves offsets, never bytes."""
    sizes = c.counts
    ts = np.cumsum(c.deltas, dtype=np.int64)
    if sizes.size:  # one cumsum over all blocks, then each block shifted to its first time
        first_rows = np.cumsum(sizes) - sizes
        keep = sizes > 0
        offsets = np.zeros(sizes.size, np.int64)
        rows = first_rows[keep]
        offsets[keep] = c.first_ts[keep] - ts[rows] + c.deltas[rows]
        ts += np.repeat(offsets, sizes)
    ids, flags, dlc, length, dev = c.ids, c.flags, c.dlc, c.length, c.dev
    bus = np.repeat(c.bus, sizes)
    starts = packed_starts(length)  # of each frame's bytes in `packed`
    if ts.size > 1 and not bool((ts[1:] >= ts[:-1]).all()):
        order = np.argsort(ts, kind="stable")
        ts, ids, flags, dlc, bus = ts[order], ids[order], flags[order], dlc[order], bus[order]
        length, starts = length[order], starts[order]
        if dev is not None:
            dev = dev[order]
    else:  # already in time order: own writable copies, not views of the joined bytes
        ids, flags, dlc, length = ids.copy(), flags.copy(), dlc.copy(), length.copy()
        dev = None if dev is None else dev.copy()
    return RawFrames(ts, ids, flags, dlc, length, c.packed, starts, bus, list(bus_names), dev)
