"""Checking one MCAP chunk: header, decompression, CRC and record framing.

A chunk is intact when it decompresses to its stated size, its CRC matches and its records
frame exactly (only Schema, Channel and Message records, every length inside the chunk).
A damaged chunk keeps the records before the point where the damage shows: the whole
records in what a zstd/lz4 stream yields before its decompression error, or the records
before a framing break (less the last one, where no CRC vouches for the bytes: contiguous
damage that breaks the framing at a record header may begin inside the record before it).
A CRC mismatch alone says nothing about where the damage is, so such a chunk keeps nothing.
"""

import struct
import threading
import zlib
from dataclasses import dataclass, field
from io import BytesIO

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Schema

from rigval.acquisition.mcap_records import MESSAGE_HEADER_BYTES

MAX_UNCOMPRESSED = 1 << 30  # a larger stated size is a damaged header, not a real chunk
_HEADER = struct.Struct("<QQQII")  # start, end, uncompressed size, CRC, compression length
_RECORD_HEAD = np.dtype([("op", "u1"), ("len", "<u8")])  # 9 bytes, unaligned
_FEED = 1024  # compressed bytes a salvaging stream decompression takes at a time
_NO_RECORDS = np.zeros(0, np.int64)
_LOCAL = threading.local()  # a zstd decompressor per thread (instances are not thread-safe)


@dataclass
class ChunkRef:
    """Where one chunk lies in the file and what the file's indexes say it holds."""

    number: int  # position among the file's chunks, 0-based, in file order
    offset: int  # file offset of the Chunk record (its opcode byte)
    length: int  # of the record's body
    start_ns: int | None = None  # message time range: summary chunk index or chunk header
    end_ns: int | None = None
    channels: dict[int, int] = field(default_factory=dict)  # channel id -> messages

    @property
    def body_offset(self) -> int:
        return self.offset + 9


@dataclass
class ChunkRecords:
    """What one checked chunk holds: every record, or the intact ones before its damage."""

    ref: ChunkRef
    data: bytes  # the decompressed records (a damaged chunk: what could be decompressed)
    starts: np.ndarray  # offset in `data` of each intact record, in order
    schemas: list[Schema]
    channels: list[Channel]
    damage: str | None = None  # why the chunk is damaged; None: intact

    def message_starts(self) -> np.ndarray:
        """Offsets of the intact Message records."""
        ops = np.frombuffer(self.data, np.uint8)[self.starts] if self.starts.size else self.starts
        return self.starts[ops == Opcode.MESSAGE]

    def messages(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(offset, channel id, log_time, record size) of each intact Message record."""
        starts = self.message_starts()
        if not starts.size:
            return starts, starts.astype(np.uint16), starts.astype(np.uint64), starts
        raw = np.frombuffer(self.data, np.uint8)
        words = np.ndarray((raw.size - 7,), "<u8", buffer=self.data, strides=(1,))  # unaligned
        channel_ids = raw[starts + 9].astype(np.uint16) | (raw[starts + 10].astype(np.uint16) << 8)
        return starts, channel_ids, words[starts + 15], words[starts + 1].astype(np.int64) + 9

    def keep_before(self, offset: int) -> None:
        """Drop the records from `offset` on (a later check found them damaged)."""
        self.starts = self.starts[self.starts < offset]


@dataclass
class DamagedChunk:
    """A chunk that failed a check, and the messages its intact part still gave."""

    ref: ChunkRef
    reason: str
    kept: dict[int, int]  # channel id -> messages kept from before the damage


def header_times(body: bytes) -> tuple[int, int] | None:
    """(message_start_time, message_end_time) from the start of a Chunk body, if readable."""
    if len(body) < 16:
        return None
    return struct.unpack_from("<QQ", body, 0)


def check_chunk(ref: ChunkRef, body: bytes) -> ChunkRecords:
    """Decompress, CRC-check and frame the records of one Chunk record body."""
    view = memoryview(body)
    try:
        compression, size, crc, packed = _parse(view)
    except ValueError as exc:
        return ChunkRecords(ref, b"", _NO_RECORDS, [], [], str(exc))
    data, error = _decompress(compression, packed, size)
    crc_bad = error is None and crc != 0 and zlib.crc32(data) != crc
    starts, schemas, channels, framing = frame_records(data)
    if framing and error is None and (crc_bad or crc == 0):
        starts = starts[:-1]  # bytes not vouched for: the damage may begin in the last record
    if crc_bad:
        error = "CRC mismatch" + (f", {framing}" if framing else "")
        if framing is None:  # nothing says where the damage is: keep nothing
            starts, schemas, channels = _NO_RECORDS, [], []
    return ChunkRecords(ref, data, starts, schemas, channels, error or framing)


def _parse(view: memoryview) -> tuple[str, int, int, memoryview]:
    """Compression, uncompressed size, CRC and the compressed records of a Chunk body."""
    if len(view) < _HEADER.size:
        raise ValueError("chunk header cut short")
    _, _, size, crc, name_len = _HEADER.unpack_from(view, 0)
    at = _HEADER.size + name_len
    if at + 8 > len(view):
        raise ValueError("chunk header unreadable (compression name runs past the chunk)")
    compression = bytes(view[_HEADER.size:at]).decode("ascii", "replace")
    (records_len,) = struct.unpack_from("<Q", view, at)
    if records_len > len(view) - at - 8:
        raise ValueError("chunk records run past the chunk record")
    if size > MAX_UNCOMPRESSED:
        raise ValueError(f"implausible uncompressed size {size}")
    return compression, size, crc, view[at + 8:at + 8 + records_len]


def _decompress(compression: str, packed: memoryview, size: int) -> tuple[bytes, str | None]:
    """The chunk's records and None, or the bytes before the damage and what went wrong."""
    if compression == "zstd":
        data, error = _zstd(packed, size)
    elif compression == "lz4":
        data, error = _lz4(packed, size)
    elif compression == "":
        data, error = bytes(packed), None
    else:
        return b"", f"unknown compression {compression[:20]!r}"
    if error is None and len(data) != size:
        error = f"decompressed to {len(data)} bytes, header says {size}"
    return data, error


def _zstd(packed: memoryview, size: int) -> tuple[bytes, str | None]:
    dctx = getattr(_LOCAL, "zstd", None)
    if dctx is None:
        dctx = _LOCAL.zstd = zstandard.ZstdDecompressor()
    try:
        framed = zstandard.frame_content_size(packed)
    except zstandard.ZstdError:
        framed = None
    salvage = lambda: dctx.decompressobj().decompress  # noqa: E731
    if framed not in (-1, size):  # a damaged frame or chunk header: salvage what decodes
        return _stream_prefix(salvage, packed, size), "zstd frame header damaged"
    try:
        return dctx.decompress(packed, max_output_size=size), None
    except zstandard.ZstdError as exc:
        return _stream_prefix(salvage, packed, size), f"zstd: {_one_line(exc)}"


def _lz4(packed: memoryview, size: int) -> tuple[bytes, str | None]:
    try:
        return lz4.frame.decompress(packed), None
    except RuntimeError as exc:
        salvage = lambda: lz4.frame.LZ4FrameDecompressor().decompress  # noqa: E731
        return _stream_prefix(salvage, packed, size), f"lz4: {_one_line(exc)}"


def _stream_prefix(decoder, packed: memoryview, size: int) -> bytes:
    """What a stream decoder (`decoder()` -> decode(piece) -> output) yields before its
    error, at most `size` bytes: fed _FEED bytes at a time, then the failing piece byte by
    byte (a block's output comes out with its last input byte, so none is lost)."""

    def feed(decode, start: int, end: int, step: int) -> tuple[bytearray, int | None]:
        out = bytearray()
        for at in range(start, end, step):
            try:
                out += decode(packed[at:min(at + step, end)])
            except (zstandard.ZstdError, RuntimeError, EOFError):
                return out, at
        return out, None

    out, failed = feed(decoder(), 0, len(packed), _FEED)
    if failed is not None:
        decode = decoder()
        replay, again = feed(decode, 0, failed, max(failed, 1))  # what went well above
        if again is None and len(replay) == len(out):
            out += feed(decode, failed, min(failed + _FEED, len(packed)), 1)[0]
    return bytes(out[:size])


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def frame_records(data: bytes) -> tuple[np.ndarray, list[Schema], list[Channel], str | None]:
    """Record offsets of a chunk's records, its Schema and Channel records, and the first
    framing error (None: the records tile the data exactly). Runs of equal-size records
    (the bulk-written messages) are checked with numpy, not one by one."""
    runs: list[np.ndarray] = []
    schemas: list[Schema] = []
    channels: list[Channel] = []
    pos, end = 0, len(data)
    error = None
    while pos < end:
        if end - pos < 9:
            error = f"record header cut short at byte {pos} of the chunk"
            break
        op, length = struct.unpack_from("<BQ", data, pos)
        error = _record_error(data, pos, op, length, end, schemas, channels)
        if error:
            break
        stride = 9 + length
        count = _run_length(data, pos, op, length, end) if op == Opcode.MESSAGE else 1
        runs.append(pos + stride * np.arange(count, dtype=np.int64))
        pos += stride * count
    starts = np.concatenate(runs) if runs else _NO_RECORDS
    return starts, schemas, channels, error


def _record_error(data: bytes, pos: int, op: int, length: int, end: int,
                  schemas: list[Schema], channels: list[Channel]) -> str | None:
    """What is wrong with the record at `pos` (None: fine); collects Schema/Channel records."""
    where = f"at byte {pos} of the chunk"
    if op not in (Opcode.MESSAGE, Opcode.SCHEMA, Opcode.CHANNEL):
        return f"record opcode 0x{op:02x} {where} (not allowed in a chunk)"
    if length > end - pos - 9:
        return f"record length {length} {where} runs past the chunk"
    if op == Opcode.MESSAGE:
        return None if length >= MESSAGE_HEADER_BYTES - 9 else f"message record too short {where}"
    stream = ReadDataStream(BytesIO(data[pos + 9:pos + 9 + length]))
    try:
        if op == Opcode.SCHEMA:
            schemas.append(Schema.read(stream))
        else:
            channels.append(Channel.read(stream))
    except Exception:  # garbage makes the mcap parsers raise struct, EOF or Unicode errors
        return f"unreadable {Opcode(op).name.lower()} record {where}"
    return None


def _run_length(data: bytes, pos: int, op: int, length: int, end: int) -> int:
    """How many records from `pos` on have this opcode and length, back to back."""
    stride = 9 + length
    room = (end - pos) // stride
    if room < 2 or data[pos + stride] != op or struct.unpack_from(
            "<Q", data, pos + stride + 1)[0] != length:
        return 1
    heads = np.ndarray((room,), _RECORD_HEAD, buffer=data, offset=pos, strides=(stride,))
    count, window = 0, 64
    while count < room:  # growing windows: cost follows the run, not the rest of the chunk
        part = heads[count:count + window]
        same = (part["op"] == op) & (part["len"] == length)
        if not same.all():
            return count + int(np.argmin(same))
        count += part.size
        window *= 4
    return count
