"""Reading rigval MCAP recordings: raw frames, metadata, attachments, DBCs, bus statistics.

Walks the file's top-level records itself, so a truncated file (killed logger, no footer or
summary) reads without any special step: every complete chunk is used, the torn tail is
ignored. Raw blocks live in their own chunks; chunks of the decoded layer are skipped
unread when a raw read does not need them.
"""

import contextlib
import functools
import os
import struct
import threading
import zlib
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import BinaryIO

import lz4.frame
import numpy as np
import zstandard
from cantools.database.can import Database
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, Metadata, Schema

from rigval.acquisition.dbc import dbc_text, load_dbc_text, load_dbc_texts
from rigval.acquisition.mcap_records import MAGIC
from rigval.acquisition.raw_frames import FLAG_ERROR, RawFrames
from rigval.acquisition.recording_format import (
    BUS_METADATA_PREFIX,
    BUS_STATS_PREFIX,
    DBC_STRICT_KEY,
    RAW_SCHEMA_NAME,
    DecodedBlock,
    parse_raw_block,
)
from rigval.base.errors import RigvalError

_RECORD_LIMIT = 1 << 32  # guard against garbage lengths in a torn tail
_LOOKAHEAD = 6  # chunks decompressed ahead of the consumer (bounds the memory held)
_LOCAL = threading.local()  # a zstd decompressor per thread (instances are not thread-safe)


@dataclass
class _ChunkRef:
    offset: int  # of the Chunk record's body
    length: int
    channels: dict[int, int] = field(default_factory=dict)  # channel id -> message count


@dataclass
class RecordingIndex:
    """What a scan of the top-level records found."""

    path: Path
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    chunks: list[_ChunkRef] = field(default_factory=list)
    complete: bool = False  # DataEnd/Footer reached: the file was closed properly
    truncated_at: int | None = None  # file offset of the torn tail, if any
    file_size: int = 0
    stream: BinaryIO | None = field(default=None, repr=False)  # the open file scanned, if given

    def message_counts(self) -> dict[int, int]:
        """Channel id -> messages, from the message indexes of the complete chunks."""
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


def scan(path: str | os.PathLike | BinaryIO) -> RecordingIndex:
    """Index a recording (a path, or an open binary file that can seek, read from its
    start) by walking its top-level records (tolerates a torn tail)."""
    if isinstance(path, str | os.PathLike):
        path = Path(path)
        if not path.is_file():
            raise RigvalError(f"recording not found: {path}")
        index = RecordingIndex(path=path, file_size=path.stat().st_size)
    else:
        index = RecordingIndex(path=Path(str(getattr(path, "name", "<stream>"))),
                               file_size=path.seek(0, os.SEEK_END), stream=path)
    with _opened(index) as f:
        if f.read(8) != MAGIC:
            raise RigvalError(f"{index.path}: not an MCAP file (bad magic)")
        pos = 8
        current: _ChunkRef | None = None
        while True:
            head = f.read(9)
            if len(head) < 9:
                if head or not index.complete:
                    index.truncated_at = pos if not index.complete else None
                break
            opcode, length = struct.unpack("<BQ", head)
            body_at = pos + 9
            if length > _RECORD_LIMIT or body_at + length > index.file_size:
                index.truncated_at = pos
                break
            if opcode == Opcode.CHUNK:
                current = _ChunkRef(body_at, length)
                index.chunks.append(current)
                f.seek(length, 1)
            elif opcode == Opcode.MESSAGE_INDEX:
                channel_id, records = struct.unpack("<HI", f.read(6))
                if current is not None:
                    current.channels[channel_id] = records // 16
                f.seek(length - 6, 1)
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA, Opcode.ATTACHMENT):
                _register(index, opcode, f.read(length))
            elif opcode in (Opcode.DATA_END, Opcode.FOOTER):
                index.complete = True
                break
            else:
                f.seek(length, 1)
            pos = body_at + length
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


def _register(index: RecordingIndex, opcode: int, body: bytes) -> None:
    stream = ReadDataStream(BytesIO(body))
    if opcode == Opcode.SCHEMA:
        s = Schema.read(stream)
        index.schemas[s.id] = s
    elif opcode == Opcode.CHANNEL:
        c = Channel.read(stream)
        index.channels[c.id] = c
    elif opcode == Opcode.METADATA:
        index.metadata.append(Metadata.read(stream))
    else:
        index.attachments.append(Attachment.read(stream))


def _new_decompressor():
    _LOCAL.zstd = zstandard.ZstdDecompressor()
    return _LOCAL.zstd


def _chunk_records(f, ref: _ChunkRef, path: Path) -> bytes | None:
    """The records of one chunk, decompressed and CRC-checked (None: damaged chunk)."""
    return _unpack_chunk(_read_chunk(f, ref), path)


def _read_chunk(f, ref: _ChunkRef) -> Chunk:
    f.seek(ref.offset)
    return Chunk.read(ReadDataStream(BytesIO(f.read(ref.length))))


def _unpack_chunk(chunk: Chunk, path: Path) -> bytes | None:
    """Decompress and CRC-check a chunk (zstd, lz4 and crc32 release the GIL)."""
    if chunk.compression == "zstd":
        dctx = getattr(_LOCAL, "zstd", None) or _new_decompressor()
        data = dctx.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise RigvalError(f"{path}: unsupported chunk compression {chunk.compression!r}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        return None  # a damaged chunk: skip it rather than return wrong frames
    return data


def _chunks_data(f, refs: list[_ChunkRef], path: Path):
    """Records of each chunk in order; two threads decompress up to _LOOKAHEAD ahead."""
    if len(refs) < 2:
        for ref in refs:
            yield _chunk_records(f, ref, path)
        return
    with ThreadPoolExecutor(max_workers=2) as pool:
        pending: deque = deque()
        for ref in refs:
            pending.append(pool.submit(_unpack_chunk, _read_chunk(f, ref), path))
            if len(pending) >= _LOOKAHEAD:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()


def iter_chunk_messages(index: RecordingIndex, channel_ids: set[int]):
    """Yield (channel id, log_time, payload memoryview) of the wanted channels, file order."""
    unknown_layout = bool(index.chunks) and not any(c.channels for c in index.chunks)
    refs = [ref for ref in index.chunks
            if unknown_layout or not ref.channels or ref.channels.keys() & channel_ids]
    with _opened(index) as f:
        for data in _chunks_data(f, refs, index.path):
            if data is None:
                continue
            view = memoryview(data)
            pos, end = 0, len(data)
            while pos + 9 <= end:
                opcode, length = struct.unpack_from("<BQ", data, pos)
                body = pos + 9
                if opcode == Opcode.MESSAGE:
                    cid = struct.unpack_from("<H", data, body)[0]
                    if cid in channel_ids:
                        log_time = struct.unpack_from("<Q", data, body + 6)[0]
                        yield cid, log_time, view[body + 22:body + length]
                elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
                    _register(index, opcode, bytes(view[body:body + length]))
                pos = body + length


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


def read_blocks(path: str | Path, bus: str | list[str] | None = None,
                index: RecordingIndex | None = None) -> list[DecodedBlock]:
    """Every raw block (of `bus`, if given) in file order."""
    index = index or scan(path)
    channels = _raw_channel_ids(index, bus)
    where = str(index.path)
    return [DecodedBlock(bytes(payload), where)
            for _, _, payload in iter_chunk_messages(index, set(channels))]


def read_raw(path: str | Path | BinaryIO, bus: str | list[str] | None = None) -> RawFrames:
    """All raw frames (of `bus`, if given) in time order, bus names in declaration order;
    `path` may be an open seekable binary file (see `scan`).

    Blocks are parsed straight into per-column byte lists (no numpy work per block), each
    column is joined once and viewed with `np.frombuffer`."""
    index = scan(path)
    channels = _raw_channel_ids(index, bus)
    bus_names = _bus_order(index, set(channels.values()))
    lookup = {name: i for i, name in enumerate(bus_names)}
    where = str(index.path)
    blocks = []
    for _, _, payload in iter_chunk_messages(index, set(channels)):
        block = parse_raw_block(payload, where)
        n = block.frame_count
        deltas = block.timestamp_delta_ns
        if ((len(deltas) != 4 * n and len(deltas) != 8 * n) or len(block.arbitration_id) != 4 * n
                or len(block.flags) != n or len(block.dlc) != n or len(block.length) != n
                or (block.device_timestamp_ns and len(block.device_timestamp_ns) != 8 * n)):
            raise RigvalError(f"{where}: raw block with inconsistent column sizes")
        blocks.append(block)
    counts = np.array([b.frame_count for b in blocks], np.int64)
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
        bus=np.array([lookup[b.bus] for b in blocks], np.uint16),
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
    return {name.removeprefix(BUS_METADATA_PREFIX): meta
            for name, meta in read_metadata(path).items()
            if name.startswith(BUS_METADATA_PREFIX)}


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
    for block in read_blocks(path, None, index):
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
