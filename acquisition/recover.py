"""Rebuild a recording whose writer died (no summary, torn tail) into a complete MCAP file.

Copies every record of the readable prefix (schemas, channels, metadata, attachments and
the messages of every complete, CRC-valid chunk), adds bus statistics counted from the raw
layer, and writes a full summary and footer.
"""

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.opcode import Opcode

from rigval.acquisition.mcap_records import McapRecordWriter
from rigval.acquisition.recording_format import BUS_STATS_PREFIX, PROFILE
from rigval.acquisition.recording_reader import _chunk_records, raw_layer_stats, scan
from rigval.acquisition.recording_writer import LIBRARY
from rigval.base.errors import RigvalError


@dataclass
class RecoverResult:
    frames: int  # raw CAN frames saved
    messages: int  # MCAP messages saved (raw blocks + decoded layer)
    chunks: int
    damaged_chunks: int
    was_complete: bool
    truncated_at: int | None


def recover(src: str | Path, dst: str | Path) -> RecoverResult:
    """Write the readable content of `src` to a new, fully indexed `dst`."""
    src, dst = Path(src), Path(dst)
    if src.resolve() == dst.resolve():
        raise RigvalError("recover: output must be a different file than the input")
    index = scan(src)
    stats = raw_layer_stats(src, index)
    try:
        out = open(dst, "wb")  # noqa: SIM115 - closed below
    except OSError as exc:
        raise RigvalError(f"cannot write {dst}: {exc.strerror}") from None
    messages = damaged = 0
    with out:
        writer = McapRecordWriter(out, profile=PROFILE, library=f"{LIBRARY} (recovered)")
        for schema in index.schemas.values():
            writer.add_schema_record(schema)
        for channel in index.channels.values():
            writer.add_channel_record(channel)
        for m in index.metadata:
            if not m.name.startswith(BUS_STATS_PREFIX):
                writer.add_metadata(m.name, dict(m.metadata))
        for a in index.attachments:
            writer.add_attachment(a.name, a.media_type, bytes(a.data), a.log_time)
        with open(src, "rb") as f:
            for ref in index.chunks:
                data = _chunk_records(f, ref, src)
                if data is None:
                    damaged += 1
                    continue
                messages += _copy_chunk(writer, data)
                writer.close_chunks()
        for bus, s in stats.items():
            writer.add_metadata(f"{BUS_STATS_PREFIX}{bus}", {
                "frames": str(s["frames"]), "error_frames": str(s["error_frames"]),
                "lost_frames": str(s["sequence_gaps"]), "recovered": "true"})
        writer.finish()
    frames = int(sum(s["frames"] for s in stats.values()))
    return RecoverResult(frames, messages, len(index.chunks) - damaged, damaged,
                         index.complete, index.truncated_at)


def _copy_chunk(writer: McapRecordWriter, data: bytes) -> int:
    """Copy the Message records of one decompressed chunk; returns how many."""
    cids, times, offsets = [], [], []
    blob = bytearray()
    pos, end = 0, len(data)
    while pos + 9 <= end:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if pos + 9 + length > end:
            break
        if opcode == Opcode.MESSAGE:
            cid, _, log_time = struct.unpack_from("<HIQ", data, pos + 9)
            cids.append(cid)
            times.append(log_time)
            offsets.append(len(blob))
            blob += data[pos:pos + 9 + length]
        pos += 9 + length
    if cids:
        writer.add_records("copy", bytes(blob), np.array(cids, np.uint16),
                           np.array(times, np.uint64), np.array(offsets, np.uint64))
    return len(cids)
