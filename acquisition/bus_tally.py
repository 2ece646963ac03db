"""One bus's figures for `rigval info`, added up block by block in time order: frames, error
frames, lost frames (sequence gaps), time span, frames per ID, the frame kinds the bus load
is rated from, and the longest reception gaps.

The writer keeps a tally of every bus it writes and stores its figures at close (metadata
`bus_tally.<bus>`), so `rigval info` answers a long session from that record instead of
reading every frame again; a recording without it (torn, recovered, imported by an older
rigval) is tallied by reading its blocks.
"""

import json
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from rigval.acquisition.bus_load import bus_seconds
from rigval.acquisition.raw_frames import FLAG_BRS, FLAG_ERROR, FLAG_EXTENDED, FLAG_FD, FLAG_REMOTE

GAP_MIN_S = 0.5  # a pause longer than this (and 10x the bus's median interval) is a gap
GAPS_KEPT = 10  # the longest gaps kept (what `rigval info` lists)
_FAST_NS = int(GAP_MIN_S * 1e9) // 10  # intervals up to this cannot make the limit exceed GAP_MIN_S
_KIND_FLAGS = FLAG_EXTENDED | FLAG_FD | FLAG_BRS | FLAG_REMOTE  # what a frame's bus time depends on
TALLY_VERSION = "1"


@dataclass
class BusFigures:
    """A bus's figures: what `rigval info` shows of it."""

    frames: int = 0
    error_frames: int = 0
    sequence_gaps: int = 0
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

    def to_record(self) -> dict[str, str]:
        """The `bus_tally.<bus>` metadata record."""
        return {
            "version": TALLY_VERSION, "frames": str(self.frames),
            "error_frames": str(self.error_frames), "sequence_gaps": str(self.sequence_gaps),
            "first_ns": str(self.first_ns), "last_ns": str(self.last_ns),
            "per_id": json.dumps(sorted(self.per_id.items())),
            "kinds": json.dumps(sorted([f, n, c] for (f, n), c in self.kinds.items())),
            "gaps": json.dumps(self.gaps),
        }

    @classmethod
    def from_record(cls, record: Mapping[str, str]) -> "BusFigures | None":
        """The figures a writer stored, or None for a record this version cannot read."""
        if record.get("version") != TALLY_VERSION:
            return None
        try:
            first = None if record["first_ns"] == "None" else int(record["first_ns"])
            last = None if record["last_ns"] == "None" else int(record["last_ns"])
            return cls(int(record["frames"]), int(record["error_frames"]),
                       int(record["sequence_gaps"]), first, last,
                       {int(k): int(c) for k, c in json.loads(record["per_id"])},
                       {(int(f), int(n)): int(c) for f, n, c in json.loads(record["kinds"])},
                       [(int(a), int(d)) for a, d in json.loads(record["gaps"])])
        except (KeyError, ValueError, TypeError):
            return None


class BusTally:
    """Adds up one bus's frames in time order, a block at a time: memory follows the IDs,
    the frame kinds and the intervals longer than _FAST_NS, not the frames. A block out of
    time order voids the tally (`ordered` False): the reader then sorts the bus whole."""

    def __init__(self) -> None:
        self.figures = BusFigures()
        self.ordered = True
        self.expected: int | None = None  # the next block's first sequence number
        self.fast = 0
        self.max_fast = 0
        self.slow_at: list[np.ndarray] = []  # time before each interval > _FAST_NS
        self.slow_dt: list[np.ndarray] = []

    def add_sequence(self, first_sequence: int, n: int) -> None:
        """Count the frames a block's sequence numbers say were lost before it."""
        if self.expected is not None and first_sequence > self.expected:
            self.figures.sequence_gaps += first_sequence - self.expected
        self.expected = first_sequence + n

    def in_order(self, ts: np.ndarray) -> bool:
        """Whether frames at `ts` continue the bus in time order."""
        last = self.figures.last_ns
        return (last is None or not ts.size or int(ts[0]) >= last) and bool(
            (ts[1:] >= ts[:-1]).all())

    def add(self, ts: np.ndarray, ids: np.ndarray, flags: np.ndarray, length: np.ndarray
            ) -> None:
        """Frames that follow the ones added so far (else the tally is void)."""
        if not ts.size or not self.ordered:
            return
        if not self.in_order(ts):
            self.ordered = False
            return
        f = self.figures
        first_frame = f.first_ns is None
        f.frames += ts.size
        f.error_frames += int(np.count_nonzero(flags & FLAG_ERROR))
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
        before = ts if f.last_ns is None else np.concatenate([[f.last_ns], ts])
        dt = np.diff(before)
        fast = dt <= _FAST_NS
        self.fast += int(np.count_nonzero(fast))
        if fast.any():
            self.max_fast = max(self.max_fast, int(dt[fast].max()))
        self.slow_at.append(before[:-1][~fast])
        self.slow_dt.append(dt[~fast])
        f.first_ns = int(ts[0]) if f.first_ns is None else f.first_ns
        f.last_ns = int(ts[-1])

    def finish(self) -> BusFigures:
        """The figures, with the GAPS_KEPT longest pauses longer than GAP_MIN_S and 10x the
        median interval."""
        f = self.figures
        f.kinds = {kind: n for kind, n in f.kinds.items() if n}  # the first frame's may be 0
        f.gaps = []
        if f.frames >= 3:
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
