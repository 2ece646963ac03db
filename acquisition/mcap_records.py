"""Low-level MCAP output: a stream of records with time-bounded chunks and bulk messages.

The mcap package's `Writer` closes a chunk only on size and adds messages one at a time
(~3.5 us each). This writer reuses `mcap.records` for every record but packs many
fixed-size Message records with one numpy call, keeps separate chunks per chunk group
(raw blocks apart from decoded per-frame messages, so raw reads skip the latter), and
lets the caller close chunks on a time bound. Output follows the MCAP spec (mcap.dev/spec).
"""

import os
import struct
import time
import zlib
from collections import defaultdict
from io import BytesIO
from typing import BinaryIO

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
ZSTD_LEVEL = 1  # 1.7x faster than level 3 for 4 % larger chunks (measured on rig traffic)
MESSAGE_HEADER_BYTES = 1 + 8 + 2 + 4 + 8 + 8  # opcode, record length, channel, sequence, log, publish


class _OpenChunk:
    """Records of one chunk being built, with its per-channel message index."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.size = 0
        self.start_ns = 0
        self.end_ns = 0
        self.count = 0
        self.index: dict[int, list[tuple[np.ndarray, np.ndarray]]] = defaultdict(list)

    def add(self, channel_id: int, log_times: np.ndarray, record_sizes: int, blob: bytes) -> None:
        n = log_times.size
        offsets = self.size + np.arange(n, dtype=np.uint64) * np.uint64(record_sizes)
        self.index[channel_id].append((log_times.astype(np.uint64), offsets))
        lo, hi = int(log_times.min()), int(log_times.max())
        self.start_ns = lo if self.count == 0 else min(self.start_ns, lo)
        self.end_ns = max(self.end_ns, hi)
        self.count += n
        self.parts.append(blob)
        self.size += len(blob)


def message_records(channel_id: int, log_times_ns: np.ndarray, rows: np.ndarray,
                    first_sequence: int = 0) -> bytes:
    """N Message records for N equal-size payload rows (N, L) uint8, as one bytes object."""
    n, width = rows.shape
    dtype = np.dtype([("op", "u1"), ("len", "<u8"), ("ch", "<u2"), ("seq", "<u4"),
                      ("log", "<u8"), ("pub", "<u8"), ("data", "u1", (width,))])
    out = np.empty(n, dtype)
    out["op"] = Opcode.MESSAGE
    out["len"] = MESSAGE_HEADER_BYTES - 9 + width
    out["ch"] = channel_id
    out["seq"] = (np.arange(n, dtype=np.uint64) + np.uint64(first_sequence)).astype(np.uint32)
    out["log"] = log_times_ns
    out["pub"] = log_times_ns
    if width:
        out["data"] = rows
    return out.tobytes()


class McapRecordWriter:
    """Writes an MCAP file: top-level schema/channel/metadata/attachment records, chunk
    groups closed by `close_chunks()` (time bound) or on size, and a full summary at `finish()`.
    """

    def __init__(self, stream: BinaryIO, *, profile: str, library: str,
                 chunk_bytes: int = 4 << 20, compression: str = "zstd", fsync: bool = False):
        if compression not in ("zstd", ""):
            raise ValueError(f"unsupported chunk compression {compression!r}")
        self._stream = stream
        self._compression = compression
        self._zstd = zstandard.ZstdCompressor(level=ZSTD_LEVEL) if compression == "zstd" else None
        self._chunk_bytes = chunk_bytes
        self._fsync = fsync
        self._offset = 0
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunks: dict[str, _OpenChunk] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = defaultdict(int)
        self._stats = Statistics(
            message_count=0, schema_count=0, channel_count=0, attachment_count=0,
            metadata_count=0, chunk_count=0, message_start_time=0, message_end_time=0,
            channel_message_counts=self._counts,
        )
        self.last_close_monotonic = time.monotonic()
        self.first_chunk_end: int | None = None  # file offset past the first whole chunk
        self._write(MAGIC)
        self._write_record(Header(profile=profile, library=library))

    @property
    def bytes_written(self) -> int:
        return self._offset

    @property
    def pending_bytes(self) -> int:
        return sum(c.size for c in self._chunks.values())

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._offset += len(data)

    def _write_record(self, record) -> int:
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        start = self._offset
        self._write(data)
        return start, len(data)

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas[schema.id] = schema
        self._stats.schema_count += 1
        self._write_record(schema)
        return schema.id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int,
                    metadata: dict[str, str]) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata))
        self._channels[channel.id] = channel
        self._stats.channel_count += 1
        self._write_record(channel)
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        start, length = self._write_record(Metadata(name=name, metadata=dict(data)))
        self._metadata_indexes.append(MetadataIndex(offset=start, length=length, name=name))
        self._stats.metadata_count += 1

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time_ns: int) -> None:
        record = Attachment(create_time=log_time_ns, log_time=log_time_ns, name=name,
                            media_type=media_type, data=data)
        start, length = self._write_record(record)
        self._attachment_indexes.append(AttachmentIndex(
            offset=start, length=length, create_time=log_time_ns, log_time=log_time_ns,
            data_size=len(data), name=name, media_type=media_type))
        self._stats.attachment_count += 1

    def add_messages(self, group: str, channel_id: int, log_times_ns: np.ndarray,
                     rows: np.ndarray, first_sequence: int = 0) -> None:
        """Append N fixed-size messages (rows (N, L) uint8) of one channel to chunk `group`."""
        n = int(log_times_ns.size)
        if n == 0:
            return
        blob = message_records(channel_id, log_times_ns, rows, first_sequence)
        self._add(group, channel_id, log_times_ns, MESSAGE_HEADER_BYTES + rows.shape[1], blob)

    def add_message(self, group: str, channel_id: int, log_time_ns: int, data: bytes,
                    sequence: int = 0) -> None:
        """Append one message of any size to chunk `group`."""
        head = struct.pack("<BQHIQQ", Opcode.MESSAGE, MESSAGE_HEADER_BYTES - 9 + len(data), channel_id,
                           sequence & 0xFFFFFFFF, log_time_ns, log_time_ns)
        self._add(group, channel_id, np.array([log_time_ns], np.uint64), 0, head + data)

    def add_schema_record(self, schema: Schema) -> None:
        """Copy a schema keeping its id (recovery)."""
        self._schemas[schema.id] = schema
        self._stats.schema_count += 1
        self._write_record(schema)

    def add_channel_record(self, channel: Channel) -> None:
        """Copy a channel keeping its id (recovery)."""
        self._channels[channel.id] = channel
        self._stats.channel_count += 1
        self._write_record(channel)

    def add_records(self, group: str, blob: bytes, channel_ids: np.ndarray,
                    log_times_ns: np.ndarray, offsets: np.ndarray) -> None:
        """Append already-serialised Message records (recovery); offsets within `blob`."""
        if channel_ids.size == 0:
            return
        chunk = self._chunks.get(group)
        if chunk is None:
            chunk = self._chunks[group] = _OpenChunk()
        base = chunk.size
        for cid in np.unique(channel_ids):
            sel = channel_ids == cid
            chunk.index[int(cid)].append((log_times_ns[sel].astype(np.uint64),
                                          offsets[sel].astype(np.uint64) + np.uint64(base)))
            self._counts[int(cid)] += int(sel.sum())
        lo, hi = int(log_times_ns.min()), int(log_times_ns.max())
        chunk.start_ns = lo if chunk.count == 0 else min(chunk.start_ns, lo)
        chunk.end_ns = max(chunk.end_ns, hi)
        chunk.count += int(channel_ids.size)
        chunk.parts.append(blob)
        chunk.size += len(blob)
        stats = self._stats
        stats.message_start_time = lo if stats.message_count == 0 else min(
            stats.message_start_time, lo)
        stats.message_end_time = max(stats.message_end_time, hi)
        stats.message_count += int(channel_ids.size)

    def _add(self, group: str, channel_id: int, log_times: np.ndarray, size: int,
             blob: bytes) -> None:
        chunk = self._chunks.get(group)
        if chunk is None:
            chunk = self._chunks[group] = _OpenChunk()
        chunk.add(channel_id, log_times, size, blob)
        n = int(log_times.size)
        self._counts[channel_id] += n
        lo, hi = int(log_times.min()), int(log_times.max())
        stats = self._stats
        stats.message_start_time = lo if stats.message_count == 0 else min(
            stats.message_start_time, lo)
        stats.message_end_time = max(stats.message_end_time, hi)
        stats.message_count += n
        if chunk.size >= self._chunk_bytes:
            self._close_chunk(group)
            self._flush_stream()

    def close_chunks(self) -> None:
        """Write every open chunk and flush the file (the time-bound crash-safety step)."""
        for group in list(self._chunks):
            self._close_chunk(group)
        self._flush_stream()
        self.last_close_monotonic = time.monotonic()

    def _flush_stream(self) -> None:
        self._stream.flush()
        if self._fsync:
            os.fsync(self._stream.fileno())

    def _close_chunk(self, group: str) -> None:
        chunk = self._chunks.pop(group, None)
        if chunk is None or chunk.count == 0:
            return
        raw = b"".join(chunk.parts)
        data = self._zstd.compress(raw) if self._zstd else raw
        record = Chunk(message_start_time=chunk.start_ns, message_end_time=chunk.end_ns,
                       uncompressed_size=len(raw), uncompressed_crc=zlib.crc32(raw),
                       compression=self._compression, data=data)
        start, length = self._write_record(record)
        index_start = self._offset
        offsets: dict[int, int] = {}
        out = BytesIO()
        for channel_id, pieces in chunk.index.items():
            times = np.concatenate([p[0] for p in pieces])
            where = np.concatenate([p[1] for p in pieces])
            order = np.argsort(times, kind="stable")
            pairs = np.empty((times.size, 2), "<u8")
            pairs[:, 0] = times[order]
            pairs[:, 1] = where[order]
            body = pairs.tobytes()
            offsets[channel_id] = index_start + out.tell()
            out.write(struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 2 + 4 + len(body), channel_id,
                                  len(body)))
            out.write(body)
        index_data = out.getvalue()
        self._write(index_data)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=chunk.start_ns, message_end_time=chunk.end_ns,
            chunk_start_offset=start, chunk_length=length, message_index_offsets=offsets,
            message_index_length=len(index_data), compression=self._compression,
            compressed_size=len(data), uncompressed_size=len(raw)))
        self._stats.chunk_count += 1
        if self.first_chunk_end is None:
            self.first_chunk_end = self._offset

    def finish(self) -> None:
        """Close the open chunks, write DataEnd, the summary section and the footer."""
        for group in list(self._chunks):
            self._close_chunk(group)
        self._write_record(DataEnd(data_section_crc=0))
        summary_start = self._offset
        builder = RecordBuilder()
        groups: list[SummaryOffset] = []

        def group(opcode: Opcode, records) -> None:
            begin = builder.count
            for record in records:
                record.write(builder)
            if builder.count > begin:
                groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + begin,
                                            group_length=builder.count - begin))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [self._stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for offset in groups:
            offset.write(builder)
        summary = builder.end()
        footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._write(summary)
        self._write_record(Footer(summary_start=summary_start,
                                  summary_offset_start=summary_offset_start, summary_crc=crc))
        self._write(MAGIC)
        self._flush_stream()
