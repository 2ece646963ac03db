"""The one way to read a session's signals: time-ordered slices of its raw frames
(`SessionFiles.iter_frames`, whatever order the files hold their blocks in), each decoded
with the one vectorised decoder, and the samples of chosen DBC signals cut out of them.

The analysis raster, `rigval export --signals`, the Rerun view of a recording and
`decode_recording` all read this way, so memory follows a slice and the chunks that overlap
in time, never the session. The canonical signals come from one bus rule (the first
bus that carries a signal) and resample by one rule (`rigval.base.signals.resample_kind`).
"""

import ctypes
import ctypes.util
import functools
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from cantools.database.can import Database
from cantools.database.can import Signal as DbcSignal

from rigval.acquisition import signal_decoder
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.signal_map import SignalSource
from rigval.base.signals import resample_kind

SLICE_FRAMES = 500_000  # raw frames decoded at a time: bounds the decoder's memory


@dataclass(frozen=True)
class SampleColumn:
    """One signal to read: where it is decoded from, its name and how it resamples;
    `source` converts to the canonical unit (None: the DBC's values)."""

    bus: str
    message: str
    signal: str
    name: str
    kind: str
    source: SignalSource | None


@dataclass
class SampleSlice:
    """One slice of the session: its first and last frame times, the frames that matched a
    DBC message, and (column, timestamp_ns, values) of each column's samples in it."""

    first_ns: int
    last_ns: int
    frames: int
    samples: list[tuple[SampleColumn, np.ndarray, np.ndarray]]


def column_kind(sig: DbcSignal, source: SignalSource | None) -> str:
    """How a column resamples: a canonical signal by the vocabulary's rule (as the analysis
    raster), any other DBC signal by its DBC kind (`signal_decoder.signal_kind`)."""
    return resample_kind(source.canonical) if source is not None else signal_decoder.signal_kind(sig)


def iter_slices(session, slice_frames: int | None = None) -> Iterator[RawFrames]:
    """The session's raw frames (every bus) in time order, about `slice_frames` (default
    SLICE_FRAMES) at a time (at most a slice and what one chunk lets go). What a chunk lets
    go is joined with the next until a slice is full, unless it is a quarter slice or more
    by itself: it is then decoded as it is, not copied into a join."""
    slice_frames = SLICE_FRAMES if slice_frames is None else slice_frames
    held, n = [], 0
    for part in session.iter_frames(block_parts=False):
        if not held and len(part) >= slice_frames // 4:
            yield part
            continue
        held.append(part)
        n += len(part)
        if n >= slice_frames:
            yield RawFrames.concat(held)
            held, n = [], 0
    if held:
        yield RawFrames.concat(held)


def iter_decoded(session, dbcs: dict[str, Database], slice_frames: int | None = None
                 ) -> Iterator[tuple[RawFrames, dict[str, dict[str, signal_decoder.DecodedMessage]]]]:
    """Per time-ordered slice: its frames and {bus: its decoded messages} for every bus of
    `dbcs`, so each message's slices follow each other in time."""
    for frames in iter_slices(session, slice_frames):
        yield frames, {bus: signal_decoder.decode_frames(frames, db, bus=bus)
                       for bus, db in dbcs.items() if bus in frames.bus_names}


def iter_samples(session, dbcs: dict[str, Database], columns: list[SampleColumn],
                 slice_frames: int | None = None) -> Iterator[SampleSlice]:
    """The samples of `columns` slice by slice in time order (present samples only, in the
    column's unit); the freed heap goes back to the system after each slice."""
    for frames, decoded in iter_decoded(session, dbcs, slice_frames):
        matched = sum(m.timestamp_ns.size for messages in decoded.values()
                      for m in messages.values())
        out = []
        for c in columns:
            m = decoded.get(c.bus, {}).get(c.message)
            if m is None:
                continue
            y = m.floats(c.signal)
            ok = np.isfinite(y)
            if ok.any():
                out.append((c, m.timestamp_ns[ok],
                            c.source.apply(y[ok]) if c.source is not None else y[ok]))
        first_ns, last_ns = int(frames.timestamp_ns[0]), int(frames.timestamp_ns[-1])
        del frames, decoded
        yield SampleSlice(first_ns, last_ns, matched, out)
        del out
        release_freed_memory()


class CanonicalSamples:
    """The canonical samples of a session, a slice at a time: per slice a list of (canonical
    name, timestamp_ns, values in the canonical unit), so a caller keeps what it derives
    (a raster, a plot), not the samples. `resolved`: per bus of `dbcs` its sources
    (`resolve_signals`). One bus rule: a signal mapped on several buses comes from the bus
    that carries it first (its earliest sample; on a tie, the bus declared first), decided
    in the slice of that sample (`chosen`, name -> source); `frames` counts the frames that
    matched a DBC message, `shadowed` the other buses that carried a signal."""

    def __init__(self, session, dbcs: dict[str, Database], resolved: dict,
                 slice_frames: int | None = None):
        self.session, self.dbcs, self.slice_frames = session, dbcs, slice_frames
        self._columns = [SampleColumn(bus, message, signal, src.canonical,
                                      resample_kind(src.canonical), src)
                         for bus in dbcs
                         for (message, signal), src in resolved.get(bus, {}).items()]
        self._rank = {bus: i for i, bus in enumerate(dbcs)}
        self.kinds = {c.name: c.kind for c in self._columns}
        self.chosen: dict[str, SignalSource] = {}
        self.frames = 0
        self.shadowed: dict[str, list[str]] = {}

    def __iter__(self) -> Iterator[list[tuple[str, np.ndarray, np.ndarray]]]:
        self.frames, self.chosen, self.shadowed = 0, {}, {}
        for piece in iter_samples(self.session, self.dbcs, self._columns, self.slice_frames):
            self.frames += piece.frames
            self._choose(piece.samples)
            out = []
            for c, ts, y in piece.samples:
                if self.chosen[c.name] is c.source:
                    out.append((c.name, ts, y))
                elif c.bus not in self.shadowed.setdefault(c.name, []):
                    self.shadowed[c.name].append(c.bus)
            yield out

    def _choose(self, samples: list[tuple[SampleColumn, np.ndarray, np.ndarray]]) -> None:
        """The bus of each signal first carried in this slice: earliest sample, then the
        bus declared first."""
        first = sorted([(int(ts[0]), self._rank[c.bus], c.source) for c, ts, _ in samples
                        if c.name not in self.chosen], key=lambda f: f[:2])
        for _, _, source in first:
            self.chosen.setdefault(source.canonical, source)

    def warnings(self) -> list[str]:
        """One line per signal that other buses carried too (after the iteration)."""
        return [f"{name} decoded on several buses: using the first ({', '.join(buses)} ignored)"
                for name, buses in self.shadowed.items()]


@functools.cache
def _malloc_trim():
    """glibc's malloc_trim, or None (another C library)."""
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
    except (OSError, AttributeError):
        return None


def release_freed_memory() -> None:
    """Hand the heap's free pages back to the system: what a slice keeps sits between freed
    temporaries, and glibc keeps the holes (a long session's peak RSS was 1.5x the memory
    in use)."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)
