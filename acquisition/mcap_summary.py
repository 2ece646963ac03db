"""Reading an MCAP file's summary section (through its footer), CRC-checked.

The summary repeats the schemas and channels and indexes every chunk, metadata and
attachment record by offset, so a closed file is read record by record at known offsets:
damage to one record cannot hide the ones after it.
"""

import struct
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from typing import BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import AttachmentIndex, Channel, ChunkIndex, MetadataIndex, Schema

from rigval.acquisition.mcap_records import MAGIC

_FOOTER = struct.Struct("<BQQQI")  # opcode, length (20), summary start, offsets start, CRC
_READERS = {Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.CHUNK_INDEX: ChunkIndex,
            Opcode.METADATA_INDEX: MetadataIndex, Opcode.ATTACHMENT_INDEX: AttachmentIndex}


@dataclass
class Summary:
    """The records of a summary section that a reader needs, by kind."""

    schemas: list[Schema] = field(default_factory=list)
    channels: list[Channel] = field(default_factory=list)
    chunk_indexes: list[ChunkIndex] = field(default_factory=list)
    metadata_indexes: list[MetadataIndex] = field(default_factory=list)
    attachment_indexes: list[AttachmentIndex] = field(default_factory=list)


def read_summary(f: BinaryIO, file_size: int) -> Summary | None:
    """The file's summary, or None when it has none or it is damaged (CRC, framing)."""
    tail = len(MAGIC) + _FOOTER.size
    if file_size < len(MAGIC) + tail:
        return None
    f.seek(file_size - tail)
    footer = f.read(tail)
    if footer[_FOOTER.size:] != MAGIC:
        return None
    op, length, start, _, crc = _FOOTER.unpack_from(footer)
    end = file_size - tail
    if op != Opcode.FOOTER or length != 20 or not len(MAGIC) <= start < end:
        return None
    f.seek(start)
    body = f.read(end - start)
    if crc and zlib.crc32(footer[:_FOOTER.size - 4], zlib.crc32(body)) != crc:
        return None
    return _parse(body)


def _parse(body: bytes) -> Summary | None:
    summary = Summary()
    lists = {Opcode.SCHEMA: summary.schemas, Opcode.CHANNEL: summary.channels,
             Opcode.CHUNK_INDEX: summary.chunk_indexes,
             Opcode.METADATA_INDEX: summary.metadata_indexes,
             Opcode.ATTACHMENT_INDEX: summary.attachment_indexes}
    pos = 0
    while pos + 9 <= len(body):
        op, length = struct.unpack_from("<BQ", body, pos)
        if length > len(body) - pos - 9:
            return None
        if op in _READERS:
            stream = ReadDataStream(BytesIO(body[pos + 9:pos + 9 + length]))
            try:
                lists[op].append(_READERS[op].read(stream))
            except Exception:  # garbage makes the mcap parsers raise struct/EOF/Unicode errors
                return None
        pos += 9 + length
    return summary if pos == len(body) else None
