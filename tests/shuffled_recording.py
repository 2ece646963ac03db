"""Rewrite a recording with its raw blocks out of time order (tests, benchmarks).

The messages are regrouped into chunks of `blocks_per_chunk` consecutive messages (default:
the file's own chunks), the chunks are written in a shuffled order and the messages shuffled
inside each, with the project's MCAP writer (`McapRecordWriter`, as `rigval recover` copies
records); schemas, channels, metadata and attachments are copied as they are. Every frame,
timestamp and sequence number stays; only the order in the file changes.
"""

from pathlib import Path

import numpy as np

from rigval.acquisition.mcap_records import McapRecordWriter
from rigval.acquisition.recording_format import PROFILE
from rigval.acquisition.recording_reader import iter_chunks, scan


def _chunk_messages(index) -> list[list[tuple[int, int, bytes]]]:
    """Per chunk, (channel id, log time, Message record bytes) of its messages."""
    out = []
    for records in iter_chunks(index):
        starts, cids, log_times, sizes = records.messages()
        data = records.data
        out.append([(cid, log, data[start:start + size]) for start, cid, log, size
                    in zip(starts.tolist(), cids.tolist(), log_times.tolist(), sizes.tolist(),
                           strict=True)])
    return out


def shuffle_blocks(src: str | Path, dst: str | Path, seed: int = 0,
                   blocks_per_chunk: int | None = None) -> Path:
    """Write `src` to `dst` with its chunks in shuffled order and the messages shuffled in
    each chunk; returns `dst`."""
    index = scan(src)
    groups = _chunk_messages(index)
    if blocks_per_chunk is not None:
        messages = [m for group in groups for m in group]
        groups = [messages[lo:lo + blocks_per_chunk]
                  for lo in range(0, len(messages), blocks_per_chunk)]
    rng = np.random.default_rng(seed)
    dst = Path(dst)
    with open(dst, "wb") as out:
        writer = McapRecordWriter(out, profile=PROFILE, library="rigval tests (shuffled)")
        for schema in index.schemas.values():
            writer.add_schema_record(schema)
        for channel in index.channels.values():
            writer.add_channel_record(channel)
        for m in index.metadata:
            writer.add_metadata(m.name, dict(m.metadata))
        for a in index.attachments:
            writer.add_attachment(a.name, a.media_type, bytes(a.data), a.log_time)
        for k in rng.permutation(len(groups)):
            group = [groups[k][i] for i in rng.permutation(len(groups[k]))]
            if not group:
                continue
            sizes = np.array([len(blob) for _, _, blob in group], np.int64)
            writer.add_records("shuffled", b"".join(blob for _, _, blob in group),
                               np.array([c for c, _, _ in group], np.uint16),
                               np.array([t for _, t, _ in group], np.uint64),
                               np.cumsum(sizes) - sizes)
            writer.close_chunks()
        writer.finish()
    return dst
