"""One bus's tally, the one per-bus record a recording stores: frames, error frames, lost
frames (sequence gaps), backward steps, time span, frames per ID, the frame kinds the bus
load is rated from, and the longest reception gaps, added up block by block.

The gap rule: a block whose first sequence number is past the one expected lost the frames
in between (`sequence_gaps`); one before it (a restart) loses none and is counted in
`sequence_backsteps`. A frame earlier than the frame before it on its bus is a backward step
in time, counted in `time_backsteps` and reported by `rigval info`; the span, IDs, frame
kinds and reception gaps are then those of the bus's frames sorted by time.

The writer tallies every bus it writes and stores the figures at close in the bus's
`bus_stats.<bus>` record (with the caller's statistics, `write_bus_stats`), so `rigval info`
answers a long session from that record instead of reading every frame again; a recording
without it (torn, recovered by an older rigval, imported by an older rigval) is tallied by
reading its blocks (`tally_blocks`). The previous format's separate `bus_tally.<bus>` record
is still read (`stored_stats`).
"""

import json
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from rigval.acquisition.bus_load import bus_seconds
from rigval.acquisition.raw_frames import FLAG_BRS, FLAG_ERROR, FLAG_EXTENDED, FLAG_FD, FLAG_REMOTE
from rigval.acquisition.recording_format import TALLY_VERSION_KEY, stored_stats
from rigval.acquisition.recording_reader import frames_from_blocks, iter_blocks, scan

GAP_MIN_S = 0.5  # a pause longer than this (and 10x the bus's median interval) is a gap
GAPS_KEPT = 10  # the longest gaps kept (what `rigval info` lists)
_FAST_NS = int(GAP_MIN_S * 1e9) // 10  # intervals up to this cannot make the limit exceed GAP_MIN_S
_KIND_FLAGS = FLAG_EXTENDED | FLAG_FD | FLAG_BRS | FLAG_REMOTE  # what a frame's bus time depends on
TALLY_VERSION = "2"  # "1": the previous format's `bus_tally` record (no backward steps)
_ORDER_FREE = ("frames", "error_frames", "sequence_gaps", "sequence_backsteps",
               "time_backsteps", "first_ns", "last_ns")  # figures kept out of time order


@dataclass
class BusFigures:
    """A bus's figures: what `rigval info` shows of it."""

    frames: int = 0
    error_frames: int = 0
    sequence_gaps: int = 0
    sequence_backsteps: int = 0
    time_backsteps: int = 0
    first_ns: int | None = None
    last_ns: int | None = None
    per_id: dict[int, int] = field(default_factory=dict)  # id | extended << 32 -> frames
    kinds: dict[tuple[int, int], int] = field(default_factory=dict)  # (flags, length) -> frames
    gaps: list[tuple[int, int]] = field(default_factory=list)  # (at_ns, length_ns), in time order

    def bus_load(self, rates: tuple[int, int | None]) -> tuple[float | None, str]:
        """(load in %, "") over the bus's time line at these bit rates, or (None, why not)."""
        span_s = (self.last_ns - self.first_ns) / 1e9 if self.frames > 1 else 0.0
        if span_s <= 0:
            return None, "fewer than two frame times"
        if not self.kinds:
            return 0.0, ""
        keys = np.array(list(self.kinds), np.int64).reshape(-1, 2)
        counts = np.array(list(self.kinds.values()), np.float64)
        busy = bus_seconds(keys[:, 0].astype(np.uint8), keys[:, 1].astype(np.uint8), *rates,
                           counts=counts)
        return 100.0 * busy / span_s, ""

    def gap_list(self, max_gaps: int = GAPS_KEPT) -> list[dict]:
        """The longest gaps (at most max_gaps, in time order), seconds from the first frame."""
        biggest = sorted(sorted(self.gaps, key=lambda g: -g[1])[:max_gaps])
        return [{"at_s": (at - self.first_ns) / 1e9, "length_s": dt / 1e9} for at, dt in biggest]

    def to_record(self, complete: bool = True) -> dict[str, str]:
        """The tally's keys of the `bus_stats.<bus>` record (`complete` False: only the
        figures that do not depend on time order, and no TALLY_VERSION_KEY)."""
        record = {key: str(getattr(self, key)) for key in _ORDER_FREE}
        if complete:
            record.update({
                TALLY_VERSION_KEY: TALLY_VERSION,
                "per_id": json.dumps(sorted(self.per_id.items())),
                "kinds": json.dumps(sorted([f, n, c] for (f, n), c in self.kinds.items())),
                "gaps": json.dumps(self.gaps)})
        return record

    @classmethod
    def from_record(cls, record: Mapping[str, str]) -> "BusFigures | None":
        """The figures a writer stored, or None for a record without every figure (or of a
        version this one cannot read)."""
        version = record.get(TALLY_VERSION_KEY)
        if version not in ("1", TALLY_VERSION):
            return None
        try:
            first, last = (None if record[k] == "None" else int(record[k])
                           for k in ("first_ns", "last_ns"))
            return cls(int(record["frames"]), int(record["error_frames"]),
                       int(record["sequence_gaps"]), int(record.get("sequence_backsteps", 0)),
                       int(record.get("time_backsteps", 0)), first, last,
                       {int(k): int(c) for k, c in json.loads(record["per_id"])},
                       {(int(f), int(n)): int(c) for f, n, c in json.loads(record["kinds"])},
                       [(int(a), int(d)) for a, d in json.loads(record["gaps"])])
        except (KeyError, ValueError, TypeError):
            return None


class BusTally:
    """Adds up one bus's frames a block at a time: memory follows the IDs, the frame kinds
    and the intervals longer than _FAST_NS, not the frames. A backward step in time voids
    the figures that depend on time order (`ordered` False): `tally_blocks` then sorts the
    bus whole; the rest (`_ORDER_FREE`) is still counted."""

    def __init__(self) -> None:
        self.figures = BusFigures()
        self.ordered = True
        self.expected: int | None = None  # the next block's first sequence number
        self.last_seen: int | None = None  # the time of the last frame added
        self.fast = 0
        self.max_fast = 0
        self.slow_at: list[np.ndarray] = []  # time before each interval > _FAST_NS
        self.slow_dt: list[np.ndarray] = []

    def add_sequence(self, first_sequence: int, n: int) -> None:
        """Count the frames a block's sequence numbers say were lost before it (a step back
        loses none: counted apart)."""
        if self.expected is not None and first_sequence > self.expected:
            self.figures.sequence_gaps += first_sequence - self.expected
        elif self.expected is not None and first_sequence < self.expected:
            self.figures.sequence_backsteps += 1
        self.expected = first_sequence + n

    def add(self, ts: np.ndarray, ids: np.ndarray, flags: np.ndarray, length: np.ndarray
            ) -> None:
        """Frames of the bus, in recording order after the ones added so far."""
        if not ts.size:
            return
        f = self.figures
        first_frame = f.frames == 0
        before = ts if self.last_seen is None else np.concatenate([[self.last_seen], ts])
        dt = np.diff(before)
        backsteps = int(np.count_nonzero(dt < 0))
        f.time_backsteps += backsteps
        self.ordered = self.ordered and not backsteps
        self.last_seen = int(ts[-1])
        f.frames += ts.size
        f.error_frames += int(np.count_nonzero(flags & FLAG_ERROR))
        lo, hi = int(ts.min()), int(ts.max())
        f.first_ns = lo if f.first_ns is None else min(f.first_ns, lo)
        f.last_ns = hi if f.last_ns is None else max(f.last_ns, hi)
        if not self.ordered:  # only the figures that do not depend on time order
            return
        # one count of (id | extended << 32, kind flags, length): frames per ID, and the frame
        # kinds the bus time is rated from (the first frame of the bus fills no time)
        ident = ids.astype(np.uint64) | (((flags & FLAG_EXTENDED) != 0).astype(np.uint64)
                                         << np.uint64(32))
        key = (ident << np.uint64(16) | (flags & _KIND_FLAGS).astype(np.uint64) << np.uint64(8)
               | length.astype(np.uint64))
        if first_frame:
            first_kind = (int(key[0]) >> 8 & 0xFF, int(key[0]) & 0xFF)
            f.kinds[first_kind] = f.kinds.get(first_kind, 0) - 1
        for k, c in zip(*np.unique(key, return_counts=True), strict=True):
            k, c = int(k), int(c)
            f.per_id[k >> 16] = f.per_id.get(k >> 16, 0) + c
            kind = (k >> 8 & 0xFF, k & 0xFF)
            f.kinds[kind] = f.kinds.get(kind, 0) + c
        fast = dt <= _FAST_NS
        self.fast += int(np.count_nonzero(fast))
        if fast.any():
            self.max_fast = max(self.max_fast, int(dt[fast].max()))
        self.slow_at.append(before[:-1][~fast])
        self.slow_dt.append(dt[~fast])

    def finish(self) -> BusFigures:
        """The figures, with the GAPS_KEPT longest pauses longer than GAP_MIN_S and 10x the
        median interval (none out of time order)."""
        f = self.figures
        f.kinds = {kind: n for kind, n in f.kinds.items() if n}  # the first frame's may be 0
        f.gaps = []
        if f.frames >= 3 and self.ordered:
            at = np.concatenate(self.slow_at)
            dt = np.concatenate(self.slow_dt)
            n = f.frames - 1
            limit = GAP_MIN_S * 1e9
            if n // 2 >= self.fast:  # the median lies among the slow intervals: find it
                slow = np.sort(dt)
                values = [self.max_fast if k < self.fast else slow[k - self.fast]
                          for k in ((n - 1) // 2, n // 2)]
                limit = max(limit, 10 * float(np.median(np.array(values, np.int64))))
            where = np.flatnonzero(dt > limit)
            biggest = where[np.argsort(dt[where], kind="stable")[::-1][:GAPS_KEPT]]
            f.gaps = [(int(at[i]), int(dt[i])) for i in sorted(biggest)]
        return f

    def record(self) -> dict[str, str]:
        """The tally's keys of the bus's `bus_stats.<bus>` record."""
        return self.finish().to_record(complete=self.ordered)


def tally_blocks(index, buses) -> dict[str, BusFigures]:
    """The figures of `buses` of a scanned recording, read block by block; a bus with a
    backward step in time is read again whole and sorted (`frames_from_blocks`), its
    backward steps and sequence figures kept from the first pass."""
    tallies = {name: BusTally() for name in buses}
    for b in iter_blocks(index.path, None, index):
        tally = tallies.get(b.bus)
        if tally is None:
            continue  # a block naming no declared bus
        tally.add_sequence(int(b.first_sequence), b.length.size)
        tally.add(b.timestamp_ns, b.arbitration_id, b.flags, b.length)
    for name, tally in list(tallies.items()):
        if tally.ordered:
            continue
        frames = frames_from_blocks(list(iter_blocks(index.path, name, index)), [name])
        in_order = BusTally()
        in_order.add(frames.timestamp_ns, frames.arbitration_id, frames.flags, frames.length)
        for key in ("sequence_gaps", "sequence_backsteps", "time_backsteps"):
            setattr(in_order.figures, key, getattr(tally.figures, key))
        tallies[name] = in_order
    return {name: tally.finish() for name, tally in tallies.items()}


def bus_stats(index) -> dict[str, dict[str, object]]:
    """Bus -> its statistics: the stored record (numbers parsed) over the figures read from
    its blocks where it has no complete tally (`source` says which)."""
    stored = stored_stats(index)
    raw = dict.fromkeys(index.raw_channels().values())
    unread = [bus for bus in raw if BusFigures.from_record(stored.get(bus, {})) is None]
    read = tally_blocks(index, unread) if unread else {}
    out: dict[str, dict[str, object]] = {}
    for bus in dict.fromkeys([*raw, *stored]):
        stats: dict[str, object] = {}
        if bus in read:
            stats.update({k: getattr(read[bus], k) for k in _ORDER_FREE})
            stats["lost_frames"] = read[bus].sequence_gaps
        for key, value in stored.get(bus, {}).items():
            stats.setdefault(key, _number(value))
        stats["source"] = "raw layer" if bus in read else "stats record"
        out[bus] = stats
    return out


def read_bus_stats(path) -> dict[str, dict[str, object]]:
    """`bus_stats` of the recording at `path`."""
    return bus_stats(scan(path))


def _number(text: str) -> object:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text
