"""Reading rigval MCAP recordings: raw frames, metadata, attachments, DBCs, bus statistics.

A closed file is read through its summary (every chunk and metadata/attachment record at
its indexed offset); a truncated one (killed logger, no footer or summary) by walking its
top-level records, so every complete chunk is used and the torn tail ignored, no flag
needed. Every chunk read is checked (rigval.acquisition.mcap_chunks): a damaged one is a
one-line RigvalError, or, for an index scanned with `skip_damaged=True`, listed in
`index.damaged` while its intact records are used. Raw blocks live in their own chunks;
chunks of the decoded layer are skipped unread when a raw read does not need them.
"""

import contextlib
import functools
import os
import struct
import zlib
from collections import deque
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import BinaryIO

import numpy as np
from cantools.database.can import Database
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, ChunkIndex, Metadata, Schema

from rigval.acquisition.dbc import dbc_text, load_dbc_text, load_dbc_texts
from rigval.acquisition.mcap_chunks import (
    ChunkRecords,
    ChunkRef,
    DamagedChunk,
    check_chunk,
    header_times,
)
from rigval.acquisition.mcap_records import MAGIC, MESSAGE_HEADER_BYTES
from rigval.acquisition.mcap_summary import Summary, read_summary
from rigval.acquisition.raw_frames import FLAG_ERROR, RawFrames
from rigval.acquisition.recording_damage import damage_entry, damage_message
from rigval.acquisition.recording_format import (
    BUS_METADATA_PREFIX,
    BUS_STATS_PREFIX,
    DBC_STRICT_KEY,
    RAW_SCHEMA_NAME,
    DecodedBlock,
    check_columns,
    parse_raw_block,
)
from rigval.base.errors import RigvalError

_RECORD_LIMIT = 1 << 32  # guard against garbage lengths in a torn tail
_LOOKAHEAD = 6  # chunks decompressed ahead of the consumer (bounds the memory held)
_TOP_LEVEL = {Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.METADATA: Metadata,
              Opcode.ATTACHMENT: Attachment}


@dataclass
class RecordingIndex:
    """What a scan of the file found, and what readers met reading its chunks."""

    path: Path
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    chunks: list[ChunkRef] = field(default_factory=list)
    complete: bool = False  # DataEnd/Footer reached or summary read: the file was closed
    truncated_at: int | None = None  # file offset of the torn tail, if any
    file_size: int = 0
    stream: BinaryIO | None = field(default=None, repr=False)  # the open file scanned, if given
    skip_damaged: bool = False  # readers skip damaged chunks instead of raising
    damaged: dict[int, DamagedChunk] = field(default_factory=dict)  # by chunk number
    damaged_records: list[str] = field(default_factory=list)  # unreadable top-level records
    frames_read: dict[str, int] = field(default_factory=dict)  # bus -> raw frames last read

    def message_counts(self) -> dict[int, int]:
        """Channel id -> messages, from the message indexes of the chunks."""
        out: dict[int, int] = {}
        for ref in self.chunks:
            for cid, n in ref.channels.items():
                out[cid] = out.get(cid, 0) + n
        return out

    def raw_channels(self) -> dict[int, str]:
        """Raw-layer channel id -> bus name."""
        out = {}
        for cid, ch in self.channels.items():
            schema = self.schemas.get(ch.schema_id)
            if schema is not None and schema.name == RAW_SCHEMA_NAME:
                out[cid] = ch.metadata.get("bus") or ch.topic.split("/")[2]
        return out


def scan(path: str | os.PathLike | BinaryIO, skip_damaged: bool = False) -> RecordingIndex:
    """Index a recording (a path, or an open binary file that can seek): through its summary
    when it has a sound one, else by walking its top-level records (tolerates a torn tail).
    `skip_damaged`: readers given this index use the intact rest of a damaged recording and
    list what they skipped in `damaged`."""
    if isinstance(path, str | os.PathLike):
        path = Path(path)
        if not path.is_file():
            raise RigvalError(f"recording not found: {path}")
        index = RecordingIndex(path=path, file_size=path.stat().st_size,
                               skip_damaged=skip_damaged)
    else:
        index = RecordingIndex(path=Path(str(getattr(path, "name", "<stream>"))),
                               file_size=path.seek(0, os.SEEK_END), stream=path,
                               skip_damaged=skip_damaged)
    with _opened(index) as f:
        if f.read(8) != MAGIC:
            raise RigvalError(f"{index.path}: not an MCAP file (bad magic)")
        summary = read_summary(f, index.file_size)
        if summary is not None and summary.chunk_indexes:
            _index_from_summary(f, index, summary)
        else:
            f.seek(8)
            _walk(f, index)
    return index


@contextlib.contextmanager
def _opened(index: RecordingIndex):
    """The recording's file at its start: the open file scanned (left open), else the path."""
    if index.stream is not None:
        index.stream.seek(0)
        yield index.stream
    else:
        with open(index.path, "rb") as f:
            yield f


def _index_from_summary(f, index: RecordingIndex, summary: Summary) -> None:
    index.complete = True
    for schema in summary.schemas:
        index.schemas[schema.id] = schema
    for channel in summary.channels:
        index.channels[channel.id] = channel
    for n, ci in enumerate(sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)):
        index.chunks.append(ChunkRef(n, ci.chunk_start_offset, max(ci.chunk_length - 9, 0),
                                     ci.message_start_time, ci.message_end_time,
                                     _message_counts(f, ci, index.file_size)))
    for entry, opcode in [*((m, Opcode.METADATA) for m in summary.metadata_indexes),
                          *((a, Opcode.ATTACHMENT) for a in summary.attachment_indexes)]:
        f.seek(entry.offset)
        record = f.read(min(entry.length, index.file_size))
        if len(record) < 9 or record[0] != opcode:
            index.damaged_records.append(f"{opcode.name.lower()} record at byte {entry.offset}")
            continue
        _register(index, opcode, record[9:], entry.offset)


def _message_counts(f, ci: ChunkIndex, file_size: int) -> dict[int, int]:
    """Channel id -> messages in one chunk, from its message index records."""
    if not ci.message_index_offsets:
        return {}
    start = min(ci.message_index_offsets.values())
    f.seek(start)
    data = f.read(min(ci.message_index_length, max(file_size - start, 0)))
    counts = {}
    pos = 0
    while pos + 15 <= len(data):
        opcode, length, channel_id, records = struct.unpack_from("<BQHI", data, pos)
        if opcode != Opcode.MESSAGE_INDEX or length < 6:
            return {}  # damaged: the chunk's layout is unknown, readers open it
        counts[channel_id] = records // 16
        pos += 9 + length
    return counts


def _walk(f, index: RecordingIndex) -> None:
    """Index by walking the top-level records from byte 8 (no summary: a torn file)."""
    pos = 8
    current: ChunkRef | None = None
    while True:
        head = f.read(9)
        if len(head) < 9:
            if head or not index.complete:
                index.truncated_at = pos if not index.complete else None
            return
        opcode, length = struct.unpack("<BQ", head)
        body_at = pos + 9
        if length > _RECORD_LIMIT or body_at + length > index.file_size:
            index.truncated_at = pos
            return
        if opcode == Opcode.CHUNK:
            times = header_times(f.read(min(length, 16))) or (None, None)
            current = ChunkRef(len(index.chunks), pos, length, *times)
            index.chunks.append(current)
        elif opcode == Opcode.MESSAGE_INDEX and length >= 6:
            channel_id, records = struct.unpack("<HI", f.read(6))
            if current is not None:
                current.channels[channel_id] = records // 16
        elif opcode in _TOP_LEVEL:
            _register(index, opcode, f.read(length), pos)
        elif opcode in (Opcode.DATA_END, Opcode.FOOTER):
            index.complete = True
            return
        pos = body_at + length
        f.seek(pos)


def _register(index: RecordingIndex, opcode: int, body: bytes, offset: int) -> None:
    """Add one top-level record to the index; an unreadable one is listed, not raised."""
    try:
        record = _TOP_LEVEL[opcode].read(ReadDataStream(BytesIO(body)))
        crc_ok = opcode != Opcode.ATTACHMENT or _attachment_crc_ok(body)
    except Exception:  # garbage makes the mcap parsers raise struct, EOF or Unicode errors
        crc_ok = False
    if not crc_ok:
        index.damaged_records.append(f"{Opcode(opcode).name.lower()} record at byte {offset}")
    elif opcode == Opcode.SCHEMA:
        index.schemas[record.id] = record
    elif opcode == Opcode.CHANNEL:
        index.channels[record.id] = record
    elif opcode == Opcode.METADATA:
        index.metadata.append(record)
    else:
        index.attachments.append(record)


def _attachment_crc_ok(body: bytes) -> bool:
    (crc,) = struct.unpack_from("<I", body, len(body) - 4)
    return crc == 0 or zlib.crc32(body[:-4]) == crc


def iter_chunks(index: RecordingIndex, channel_ids: set[int] | None = None,
                chunks: list[ChunkRef] | None = None) -> Iterator[ChunkRecords]:
    """The checked chunks that may hold `channel_ids` (None: every chunk), in file order
    (or those of `chunks`, in its order); two threads decompress up to _LOOKAHEAD ahead.
    A damaged chunk raises a one-line RigvalError, or with `index.skip_damaged` goes to
    `index.damaged` and yields only its intact records before the damage."""
    refs = index.chunks if chunks is None else chunks
    refs = refs if channel_ids is None else _chunks_for(index, channel_ids, refs)
    with _opened(index) as f:
        for records in _checked(f, refs, index.file_size):
            for schema in records.schemas:
                index.schemas[schema.id] = schema
            for channel in records.channels:
                index.channels[channel.id] = channel
            if records.damage is not None:
                _note_damage(index, records)
            yield records


def _chunks_for(index: RecordingIndex, channel_ids: set[int], refs: list[ChunkRef]
                ) -> list[ChunkRef]:
    unknown_layout = bool(index.chunks) and not any(c.channels for c in index.chunks)
    return [ref for ref in refs
            if unknown_layout or not ref.channels or ref.channels.keys() & channel_ids]


def _checked(f, refs: list[ChunkRef], file_size: int) -> Iterator[ChunkRecords]:
    def body(ref: ChunkRef) -> bytes:
        f.seek(ref.body_offset)
        return f.read(min(ref.length, max(file_size - ref.body_offset, 0)))

    if len(refs) < 2:
        for ref in refs:
            yield check_chunk(ref, body(ref))
        return
    with ThreadPoolExecutor(max_workers=2) as pool:  # zstd, lz4 and crc32 release the GIL
        pending: deque = deque()
        for ref in refs:
            pending.append(pool.submit(check_chunk, ref, body(ref)))
            if len(pending) >= _LOOKAHEAD:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()


def _note_damage(index: RecordingIndex, records: ChunkRecords) -> None:
    """List a damaged chunk (or raise): its salvaged raw blocks must parse, the rest go."""
    raw = set(index.raw_channels())
    starts, cids, _, sizes = records.messages()
    for start, cid, size in zip(starts.tolist(), cids.tolist(), sizes.tolist(), strict=True):
        if cid in raw:
            try:
                DecodedBlock(_payload(records.data, start, size))
            except RigvalError:
                records.keep_before(start)
                break
    cids, counts = np.unique(records.messages()[1], return_counts=True)
    damaged = DamagedChunk(records.ref, records.damage,
                           dict(zip(cids.tolist(), counts.tolist(), strict=True)))
    if not index.skip_damaged:
        raise RigvalError(damage_message(index.path, [damage_entry(index, damaged)]))
    index.damaged[records.ref.number] = damaged


def _payload(data: bytes, start: int, size: int) -> memoryview:
    return memoryview(data)[start + MESSAGE_HEADER_BYTES:start + size]


def iter_chunk_messages(index: RecordingIndex, channel_ids: set[int],
                        chunks: list[ChunkRef] | None = None):
    """Yield (channel id, log_time, payload memoryview) of the wanted channels, file order
    (of `chunks` only, in its order, if given)."""
    wanted = np.zeros(1 << 16, bool)  # by channel id (uint16)
    wanted[list(channel_ids)] = True
    for records in iter_chunks(index, channel_ids, chunks):
        starts, cids, log_times, sizes = records.messages()
        keep = wanted[cids]
        for start, cid, log_time, size in zip(starts[keep].tolist(), cids[keep].tolist(),
                                              log_times[keep].tolist(), sizes[keep].tolist(),
                                              strict=True):
            yield cid, log_time, _payload(records.data, start, size)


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
        block = parse_raw_block(payload, where)
        check_columns(block, where)
        blocks.append(block)
        bus_of_block.append(lookup[channels[cid]])
    counts = np.array([b.frame_count for b in blocks], np.int64)
    per_bus = np.bincount(np.array(bus_of_block, np.int64), counts, len(bus_names))
    index.frames_read.update({name: int(n) for name, n in zip(bus_names, per_bus, strict=True)})
    length = _joined(blocks, "length", np.uint8)
    packed = _joined(blocks, "data", np.uint8)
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
    packed: np.ndarray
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
        packed=cat([b.packed_data for b in blocks], np.uint8), dev=dev)
    return _assemble(columns, bus_names)


def _assemble(c: _Columns, bus_names: list[str]) -> RawFrames:
    """RawFrames sorted by time from concatenated block columns.

    Payload bytes are gathered straight into their sorted row, one length class at a time,
    so the cost follows the payload bytes, not N x width.
    """
    sizes = c.counts
    ts = np.cumsum(c.deltas, dtype=np.int64)
    if sizes.size:  # one cumsum over all blocks, then each block shifted to its first time
        first_rows = np.cumsum(sizes) - sizes
        keep = sizes > 0
        offsets = np.zeros(sizes.size, np.int64)
        rows = first_rows[keep]
        offsets[keep] = c.first_ts[keep] - ts[rows] + c.deltas[rows]
        ts += np.repeat(offsets, sizes)
    n = ts.size
    ids, flags, dlc, length, packed, dev = c.ids, c.flags, c.dlc, c.length, c.packed, c.dev
    bus = np.repeat(c.bus, sizes)
    starts = np.cumsum(length, dtype=np.int64) - length  # of each frame's bytes in `packed`
    if n > 1 and not bool((ts[1:] >= ts[:-1]).all()):
        order = np.argsort(ts, kind="stable")
        ts, ids, flags, dlc, bus = ts[order], ids[order], flags[order], dlc[order], bus[order]
        length, starts = length[order], starts[order]
        if dev is not None:
            dev = dev[order]
    else:  # already in time order: own writable copies, not views of the joined bytes
        ids, flags, dlc, length = ids.copy(), flags.copy(), dlc.copy(), length.copy()
        dev = None if dev is None else dev.copy()
    counts = np.bincount(length, minlength=1)
    width = int(np.flatnonzero(counts)[-1]) if n else 0
    data = np.zeros((n, width), np.uint8)
    words_per_row = width // 8 if width % 8 == 0 else 0
    flat_words = data.reshape(-1).view("<u8") if words_per_row else None
    unaligned = (np.ndarray(shape=(packed.size - 7,), dtype="<u8", buffer=packed, strides=(1,))
                 if packed.size >= 8 else None)  # a uint64 starting at every byte
    for size in (np.flatnonzero(counts[1:]) + 1).tolist():
        rows = np.flatnonzero(length == size)
        src_start = starts[rows]
        if flat_words is not None and unaligned is not None and size % 8 == 0:
            base = rows * words_per_row
            for k in range(size // 8):  # whole 8-byte words: 1-D gathers and scatters
                flat_words[base + k] = unaligned[src_start + 8 * k]
        else:
            data[rows, :size] = np.lib.stride_tricks.sliding_window_view(packed, size)[src_start]
    return RawFrames(ts, ids, flags, dlc, length, data, bus, list(bus_names), dev)


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """Metadata records by name (`session`, `bus.<name>`, `bus_stats.<name>`, ...)."""
    return {m.name: dict(m.metadata) for m in scan(path).metadata}


def read_attachments(path: str | Path) -> dict[str, bytes]:
    """Attachments by name (the DBC files, ...)."""
    return {a.name: bytes(a.data) for a in scan(path).attachments}


def read_bus_config(path: str | Path) -> dict[str, dict[str, str]]:
    """Bus name -> its configuration record (interface, channel, bitrate, fd, dbc, ...)."""
    return bus_config(scan(path))


def bus_config(index: RecordingIndex) -> dict[str, dict[str, str]]:
    """`read_bus_config` of a scanned recording."""
    return {m.name.removeprefix(BUS_METADATA_PREFIX): dict(m.metadata)
            for m in index.metadata if m.name.startswith(BUS_METADATA_PREFIX)}


@functools.lru_cache(maxsize=16)
def _parsed_dbc(text: str, where: str, strict: bool) -> Database:
    """DBC text -> Database, parsed once per distinct text (a batch shares one rig.dbc and
    parsing costs ~0.1 s). Readers never mutate the Database."""
    return load_dbc_text(text, where, strict=strict)


def bus_dbcs(index) -> dict[str, Database]:
    """Bus name -> the cantools Database of the DBC file(s) attached for that bus, from a
    scanned recording (`scan(path)`), parsed as strictly as when it was written (`dbc_strict`);
    a bus with one DBC shares a cached parse."""
    attachments = {a.name: dbc_text(bytes(a.data)) for a in index.attachments}
    out: dict[str, Database] = {}
    for m in index.metadata:
        if not m.name.startswith(BUS_METADATA_PREFIX):
            continue
        names = [n for n in m.metadata.get("dbc", "").split(",") if n]
        missing = [n for n in names if n not in attachments]
        if missing:
            raise RigvalError(f"{index.path}: DBC attachment {missing[0]!r} is missing")
        if not names:
            continue
        strict = m.metadata.get(DBC_STRICT_KEY) != "false"
        if len(names) == 1:
            db = _parsed_dbc(attachments[names[0]], f"{index.path}:{names[0]}", strict)
        else:  # several DBCs on one bus: merged into a fresh Database, not cached
            db = load_dbc_texts([(f"{index.path}:{n}", attachments[n]) for n in names],
                                strict=strict)
        out[m.name.removeprefix(BUS_METADATA_PREFIX)] = db
    return out


def read_bus_dbcs(path: str | Path) -> dict[str, Database]:
    """Bus name -> the cantools Database of the DBC file(s) attached for that bus."""
    return bus_dbcs(scan(path))


def read_bus_stats(path: str | Path) -> dict[str, dict[str, object]]:
    """Per-bus statistics: the logger's `bus_stats.<bus>` record where the file has one,
    otherwise (a file not closed) counted from the raw layer; sequence gaps count as lost."""
    index = scan(path)
    stored = {m.name.removeprefix(BUS_STATS_PREFIX): dict(m.metadata)
              for m in index.metadata if m.name.startswith(BUS_STATS_PREFIX)}
    derived = raw_layer_stats(path, index)
    out: dict[str, dict[str, object]] = {}
    for bus in dict.fromkeys([*derived, *stored]):
        stats: dict[str, object] = dict(derived.get(bus, {}))
        for key, value in stored.get(bus, {}).items():
            stats[key] = _number(value)
        stats["source"] = "stats record" if bus in stored else "raw layer"
        out[bus] = stats
    return out


def raw_layer_stats(path: str | Path, index: RecordingIndex | None = None
                    ) -> dict[str, dict[str, object]]:
    """Frames, error frames, sequence gaps (lost frames), first/last time per bus."""
    index = index or scan(path)
    out: dict[str, dict[str, object]] = {}
    expected: dict[str, int] = {}
    for block in iter_blocks(path, None, index):  # a block at a time: memory stays flat
        n = block.length.size
        s = out.setdefault(block.bus, {"frames": 0, "error_frames": 0, "sequence_gaps": 0,
                                       "first_ns": None, "last_ns": None})
        s["frames"] += n
        s["error_frames"] += int(np.count_nonzero(block.flags & FLAG_ERROR))
        if block.bus in expected and block.first_sequence != expected[block.bus]:
            s["sequence_gaps"] += int(block.first_sequence) - expected[block.bus]
        expected[block.bus] = int(block.first_sequence) + n
        if n:
            lo, hi = int(block.timestamp_ns.min()), int(block.timestamp_ns.max())
            s["first_ns"] = lo if s["first_ns"] is None else min(s["first_ns"], lo)
            s["last_ns"] = hi if s["last_ns"] is None else max(s["last_ns"], hi)
    return out


def _number(text: str) -> object:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text
