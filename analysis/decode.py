"""Decoded signals as pandas tables for the analysis: one DataFrame per DBC message, the
long (tidy) table and canonical-signal series, on top of the one vectorised decoder
(`rigval.acquisition.signal_decoder`, equal to cantools' decode with allow_truncated).

A signal absent from a frame (another multiplexer page, or a frame too short to hold it) is
NaN in a float column and <NA> in an integer one; value tables stay integer codes.
"""

import ctypes
import ctypes.util
import functools
from collections.abc import Iterator, Mapping

import numpy as np
import pandas as pd
from cantools.database.can import Database

from rigval.acquisition import signal_decoder
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.signal_map import SignalSource, resolve_signals
from rigval.base.errors import RigvalError


def _column(values: np.ndarray, present: np.ndarray | None):
    """A DataFrame column: the values, with absent frames as NaN (float) or <NA> (int)."""
    if present is None:
        return values
    if values.dtype.kind == "f":
        return np.where(present, values, np.nan)
    return pd.arrays.IntegerArray(values, ~present)


def _tables(
    decoded: dict[str, signal_decoder.DecodedMessage], t0_ns: int
) -> dict[str, pd.DataFrame]:
    """Per message: `timestamp_ns`, `time_s` (seconds since t0_ns) and one column per signal."""
    out = {}
    for name, m in decoded.items():
        columns = {s: _column(v, m.present[s]) for s, v in m.values.items()}
        frame = {"timestamp_ns": m.timestamp_ns, "time_s": (m.timestamp_ns - t0_ns) / 1e9}
        out[name] = pd.DataFrame(frame | columns, copy=False)
    return out


def decode_frames(
    frames: RawFrames,
    db: Database,
    *,
    bus: str | None = None,
    t0_ns: int | None = None,
) -> dict[str, pd.DataFrame]:
    """Decode every frame that matches a DBC message: one DataFrame per message name with
    `timestamp_ns`, `time_s` (seconds since t0_ns, default the first frame) and one column
    per signal. Remote and error frames are skipped; `bus` restricts to one bus name."""
    if t0_ns is None:
        t0_ns = int(frames.timestamp_ns[0]) if len(frames) else 0
    return _tables(signal_decoder.decode_frames(frames, db, bus=bus), t0_ns)


GROUP_FRAMES = 500_000  # raw frames of one bus decoded at a time: bounds the decoder's memory


@functools.cache
def _malloc_trim():
    """glibc's malloc_trim, or None (another C library)."""
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
    except (OSError, AttributeError):
        return None


def _release_freed_memory() -> None:
    """Hand the heap's free pages back to the system: the kept samples of each decoded
    group sit between freed temporaries, and glibc keeps the holes their joining leaves
    (a long session's peak RSS was 1.5x the memory in use)."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


def _session_dbcs(session, bus: str | None, db: Database | None) -> dict[str, Database]:
    """Bus name -> the DBC to decode it with: `db` for `bus` (or every bus), else the
    embedded ones (of `bus` alone, if given)."""
    if db is not None:
        return dict.fromkeys([bus] if bus is not None else session.buses(), db)
    dbcs = session.bus_dbcs()
    if bus is None:
        return dbcs
    if bus not in dbcs:
        raise RigvalError(f"{session.label}: no DBC for bus {bus!r}")
    return {bus: dbcs[bus]}


class DecodedGroups:
    """Iterate slices of a session, each {bus: its decoded messages} for about `group_frames`
    raw frames of all buses together, in file order: the session is read once, never more
    than a slice held. A message's slices follow each other in time except where blocks
    overlap; a stable sort of the joined slices then gives the order of decoding all at
    once. After the iteration, `first_ns` is the session's first raw frame time (any bus),
    the t0 of time_s."""

    def __init__(self, session, dbcs: dict[str, Database], group_frames: int | None = None):
        self.session, self.dbcs = session, dbcs
        self.group_frames = GROUP_FRAMES if group_frames is None else group_frames
        self.first_ns = 0

    def __iter__(self) -> Iterator[dict[str, dict[str, signal_decoder.DecodedMessage]]]:
        groups: dict[str, list] = {name: [] for name in self.dbcs}
        held = 0
        first = None
        for block in self.session.iter_blocks():
            if not block.length.size:
                continue
            start = int(block.timestamp_ns[0])
            first = start if first is None else min(first, start)
            if block.bus not in groups:
                continue
            groups[block.bus].append(block)
            held += block.length.size
            if held >= self.group_frames:
                yield self._decoded(groups)
                groups, held = {name: [] for name in self.dbcs}, 0
        self.first_ns = 0 if first is None else first
        if held:
            yield self._decoded(groups)

    def _decoded(self, groups: dict[str, list]) -> dict[str, dict[str, signal_decoder.DecodedMessage]]:
        return {name: signal_decoder.decode_blocks(blocks, self.dbcs[name])
                for name, blocks in groups.items() if blocks}


def _time_order(ts: np.ndarray) -> np.ndarray | None:
    """The stable sort of `ts`, or None when it is already in time order."""
    if ts.size < 2 or bool((ts[1:] >= ts[:-1]).all()):
        return None
    return np.argsort(ts, kind="stable")


def _joined(parts: list[np.ndarray], order: np.ndarray | None) -> np.ndarray:
    out = np.concatenate(parts)
    return out if order is None else out[order]


def _joined_message(parts: list[signal_decoder.DecodedMessage]
                    ) -> signal_decoder.DecodedMessage:
    """One message decoded group by group, as if decoded at once."""
    if len(parts) == 1:
        return parts[0]
    order = _time_order(np.concatenate([p.timestamp_ns for p in parts]))
    values, present = {}, {}
    for s in parts[0].values:
        values[s] = _joined([p.values[s] for p in parts], order)
        present[s] = None if all(p.present[s] is None for p in parts) else _joined(
            [np.ones(p.timestamp_ns.size, bool) if p.present[s] is None else p.present[s]
             for p in parts], order)
    ts = _joined([p.timestamp_ns for p in parts], order)
    return signal_decoder.DecodedMessage(parts[0].name, ts, values, present)


def decode_recording(
    path, *, bus: str | None = None, db: Database | None = None
) -> dict[str, pd.DataFrame]:
    """Decode a rigval recording (a truncated one too) - a file, or the segments of one
    session (`rigval.acquisition.session_files.SessionFiles`) on one time base - with the DBC
    embedded for each bus (or `db`). Keys are message names; with several decoded buses,
    "bus/message". The raw blocks are decoded a group at a time (`DecodedGroups`)."""
    from rigval.acquisition.session_files import open_session

    session = open_session(path)
    dbcs = _session_dbcs(session, bus, db)
    parts: dict[str, dict[str, list]] = {name: {} for name in dbcs}
    groups = DecodedGroups(session, dbcs)
    for group in groups:
        for name, decoded in group.items():
            for message, m in decoded.items():
                parts[name].setdefault(message, []).append(m)
    out: dict[str, pd.DataFrame] = {}
    for name, messages in parts.items():
        joined = {k: _joined_message(v) for k, v in messages.items()}
        prefix = f"{name}/" if len(dbcs) > 1 else ""
        out.update({prefix + k: v for k, v in _tables(joined, groups.first_ns).items()})
    return out


class CanonicalGroups:
    """The canonical samples of a session, a slice (`DecodedGroups`) at a time: per slice a
    list of (bus, canonical name, timestamp_ns, values in the canonical unit), so a caller
    keeps what it derives from them (a raster, a plot), not the samples. `frames` counts the
    frames that matched a DBC message. `resolved`: per bus the signal sources
    (`resolve_signals`); default the DBCs' own."""

    def __init__(self, session, dbcs: dict[str, Database], resolved: dict | None = None,
                 group_frames: int | None = None):
        self.groups = DecodedGroups(session, dbcs, group_frames)
        self.resolved = resolved
        self.frames = 0

    def __iter__(self) -> Iterator[list[tuple[str, str, np.ndarray, np.ndarray]]]:
        for group in self.groups:
            pieces = []
            for name, decoded in group.items():
                self.frames += sum(m.timestamp_ns.size for m in decoded.values())
                tables = _tables(decoded, 0)
                sources = (self.resolved[name] if self.resolved is not None
                           else self.groups.dbcs[name])
                pieces += [(name, signal, ts, y) for signal, (ts, y)
                           in canonical_series(tables, sources, "timestamp_ns").items()]
            del group
            yield pieces
            del pieces
            _release_freed_memory()


def to_long(decoded: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """One row per (frame, present signal): timestamp_ns, time_s, message, signal, value."""
    parts = []
    for message, df in decoded.items():
        for name in df.columns[2:]:
            col = df[name]
            ok = col.notna().to_numpy()
            parts.append(
                pd.DataFrame(
                    {
                        "timestamp_ns": df["timestamp_ns"].to_numpy()[ok],
                        "time_s": df["time_s"].to_numpy()[ok],
                        "message": message,
                        "signal": name,
                        "value": col.to_numpy(dtype=np.float64, na_value=np.nan)[ok],
                    }
                )
            )
    cols = ["timestamp_ns", "time_s", "message", "signal", "value"]
    if not parts:
        return pd.DataFrame(columns=cols)
    return pd.concat(parts, ignore_index=True).sort_values("timestamp_ns", kind="stable")


def value_tables(db: Database) -> dict[tuple[str, str], dict[int, str]]:
    """(message, signal) -> {code: label} for every signal with a value table."""
    return {
        (msg.name, sig.name): {int(k): str(v) for k, v in sig.choices.items()}
        for msg in db.messages
        for sig in msg.signals
        if sig.choices
    }


def canonical_series(
    decoded: dict[str, pd.DataFrame], sources: Database | Mapping[tuple[str, str], SignalSource],
    time_column: str = "time_s",
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Canonical name -> (time_s, float values in the canonical unit) of the present samples
    of its DBC signal. `sources`: one bus's resolved signals (`resolve_signals`), or a
    Database whose CanonicalName attributes name them; the times from `time_column`
    ("timestamp_ns" keeps the recorded nanoseconds)."""
    if isinstance(sources, Database):
        sources = resolve_signals({None: sources})[None]
    out = {}
    for (message, signal), source in sources.items():
        df = decoded.get(message)
        if df is None or signal not in df:
            continue
        y = df[signal].to_numpy(dtype=np.float64, na_value=np.nan)
        ok = np.isfinite(y)
        out[source.canonical] = (df[time_column].to_numpy()[ok], source.apply(y[ok]))
    return out
