"""A session's raw frames in time order, a block at a time (replay, raw export).

The raw blocks of the buses of one file interleave with overlapping time ranges, and a
rotated session's segments overlap at their edges (a block goes whole into one file). The
blocks are merged with a watermark: every bus's blocks follow each other in time (the
logger and the writers write a bus in reception order), so no block still to come holds a
frame earlier than the latest frame seen on each bus that has blocks to come (counted from
the files' message indexes). Frames before the lowest of these go out; the rest wait, so
what is held is about one block per bus. A file that writes one bus whole before the next
is still merged right, only held longer.
"""

from collections.abc import Iterable, Iterator

import numpy as np

from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_format import DecodedBlock
from rigval.acquisition.recording_reader import frames_from_blocks


def block_counts(indexes: Iterable, buses: list[str]) -> dict[str, int | None]:
    """Bus -> raw blocks in the scanned files (`RecordingIndex`es), None where a file's
    message indexes do not say (a torn last chunk)."""
    counts: dict[str, int | None] = dict.fromkeys(buses, 0)
    for index in indexes:
        known = all(ref.channels for ref in index.chunks)
        per_channel = index.message_counts()
        for cid, name in index.raw_channels().items():
            if name in counts and counts[name] is not None:
                counts[name] = counts[name] + per_channel.get(cid, 0) if known else None
    return counts


def merge_blocks(blocks: Iterable[DecodedBlock], bus_names: list[str],
                 counts: dict[str, int | None]) -> Iterator[RawFrames]:
    """The frames of `blocks` (file order) in time order, ties in file order, as parts that
    follow each other in time; `counts`: bus -> blocks to come (None: unknown)."""
    remaining = dict(counts)
    latest: dict[str, int] = {}
    held: RawFrames | None = None
    for block in blocks:
        bus = block.bus
        if remaining.get(bus) is not None:
            remaining[bus] -= 1
        if block.length.size:
            part = frames_from_blocks([block], bus_names)
            last_ns = int(part.timestamp_ns[-1])
            latest[bus] = max(latest.get(bus, last_ns), last_ns)
            held = part if held is None else _merged(held, part)
        if held is None:
            continue
        waiting = [b for b, n in remaining.items() if n != 0]
        if any(b not in latest for b in waiting):
            continue
        if waiting:
            mark = min(latest[b] for b in waiting)
            k = int(np.searchsorted(held.timestamp_ns, mark, side="left"))
        else:
            k = len(held)
        if k:
            yield held.take(slice(0, k))
            held = held.take(slice(k, None))
    if held is not None and len(held):
        yield held


def _merged(held: RawFrames, part: RawFrames) -> RawFrames:
    """Two time-sorted parts as one, sorted stably (the held frames first on a tie)."""
    both = RawFrames.concat([held, part])
    if len(held) and len(part) and part.timestamp_ns[0] < held.timestamp_ns[-1]:
        both = both.take(np.argsort(both.timestamp_ns, kind="stable"))
    return both
