"""A session's raw frames in time order, a chunk at a time, whatever order the file holds
its blocks in (replay, raw export, the signal export and the analysis all read this way).

Every chunk's index (summary chunk index, else its own header) gives the earliest log time
of its messages, and a raw block's log time is its first frame's, the earliest of its
frames (a bus's frames are written in reception order). The chunks of all the session's
files are read in the order of those start times: no chunk still to come holds a frame
earlier than the next chunk's start, so the frames before it go out and the rest wait.
What is held is the chunks that overlap in time (about one; the segments of a rotated
session overlap at their edges), not the session, for blocks written in any order.
"""

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from rigval.acquisition.mcap_chunks import ChunkRef
from rigval.acquisition.raw_frames import RawFrames
from rigval.base.errors import RigvalError


@dataclass(frozen=True)
class PlannedChunk:
    """One chunk to read: the earliest frame it may hold, its file (position in the
    session) and where it lies in that file."""

    start_ns: int
    segment: int
    ref: ChunkRef


def chunk_plan(chunks_per_file: Iterable[Iterable[ChunkRef]]) -> list[PlannedChunk]:
    """The chunks of the session's files in the order to read them: by start time, ties in
    file order; a chunk whose start is unknown (an unreadable header) first."""
    planned = [PlannedChunk(-1 if ref.start_ns is None else int(ref.start_ns), k, ref)
               for k, refs in enumerate(chunks_per_file) for ref in refs]
    return sorted(planned, key=lambda p: (p.start_ns, p.segment, p.ref.number))


def merge_chunks(chunks: Iterable[tuple[RawFrames, np.ndarray]], starts_ns: list[int],
                 where: str = "recording", block_parts: bool = True) -> Iterator[RawFrames]:
    """The frames of `chunks` (each a chunk's frames sorted by time and its blocks' first
    frame times, read in `chunk_plan` order; `starts_ns` the plan's start times) in time
    order, ties in reading order, as parts that follow each other in time: about a block
    each (`block_parts`), else all a chunk lets go at once. RigvalError for a block with a
    frame before its own time."""
    held: RawFrames | None = None
    sent_ns = None  # the last frame time handed out
    for k, (part, block_starts_ns) in enumerate(chunks):
        if len(part):
            if sent_ns is not None and int(part.timestamp_ns[0]) < sent_ns:
                raise RigvalError(f"{where}: a raw block holds a frame before its block's "
                                  "time (frames not in reception order); the session cannot "
                                  "be read in time order")
            held = part if held is None or not len(held) else _merged(held, part)
        if held is None or not len(held):
            continue
        mark = starts_ns[k + 1] if k + 1 < len(starts_ns) else None
        # frames at the next start go too: a later chunk's frame at that time follows them (ties
        # in reading order), so a chunk is not held (and copied into a merge) for those
        n = len(held) if mark is None else int(np.searchsorted(held.timestamp_ns, mark, "right"))
        if n:
            sent_ns = int(held.timestamp_ns[n - 1])
            out = held.take(slice(0, n))
            if block_parts:
                yield from _block_parts(out, block_starts_ns)
            else:
                yield out
            held = held.take(slice(n, None))
    if held is not None and len(held):
        yield held


def _block_parts(frames: RawFrames, block_starts_ns: np.ndarray) -> Iterator[RawFrames]:
    """`frames` (time-sorted) cut where the chunk's blocks start, into parts of at least a
    mean block: a consumer (replay, a format writer) gets about a block at a time."""
    if not block_starts_ns.size:
        yield frames
        return
    least = max(len(frames) // block_starts_ns.size, 1)
    starts = np.sort(block_starts_ns)
    lo = 0
    for cut in np.searchsorted(frames.timestamp_ns, starts, "left").tolist():
        if cut - lo >= least and len(frames) - cut >= least:
            yield frames.take(slice(lo, cut))
            lo = cut
    yield frames.take(slice(lo, None))


def _merged(held: RawFrames, part: RawFrames) -> RawFrames:
    """Two time-sorted parts as one, sorted stably (the held frames first on a tie)."""
    both = RawFrames.concat([held, part])
    if len(held) and len(part) and part.timestamp_ns[0] < held.timestamp_ns[-1]:
        both = both.take(np.argsort(both.timestamp_ns, kind="stable"))
    return both
