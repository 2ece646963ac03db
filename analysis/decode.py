"""Decoded signals as pandas tables for the analysis: one DataFrame per DBC message, the
long (tidy) table and canonical-signal series, on top of the one vectorised decoder
(`rigval.acquisition.signal_decoder`, equal to cantools' decode with allow_truncated).

A signal absent from a frame (another multiplexer page, or a frame too short to hold it) is
NaN in a float column and <NA> in an integer one; value tables stay integer codes.
"""

from collections.abc import Mapping

import numpy as np
import pandas as pd
from cantools.database.can import Database

from rigval.acquisition import signal_decoder
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.session_samples import iter_decoded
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


def _joined_message(parts: list[signal_decoder.DecodedMessage]
                    ) -> signal_decoder.DecodedMessage:
    """One message decoded slice by slice (slices in time order), as if decoded at once."""
    if len(parts) == 1:
        return parts[0]
    values, present = {}, {}
    for s in parts[0].values:
        values[s] = np.concatenate([p.values[s] for p in parts])
        present[s] = None if all(p.present[s] is None for p in parts) else np.concatenate(
            [np.ones(p.timestamp_ns.size, bool) if p.present[s] is None else p.present[s]
             for p in parts])
    ts = np.concatenate([p.timestamp_ns for p in parts])
    return signal_decoder.DecodedMessage(parts[0].name, ts, values, present)


def decode_recording(
    path, *, bus: str | None = None, db: Database | None = None
) -> dict[str, pd.DataFrame]:
    """Decode a rigval recording (a truncated one too) - a file, or the segments of one
    session (`rigval.acquisition.session_files.SessionFiles`) on one time base - with the DBC
    embedded for each bus (or `db`). Keys are message names; with several decoded buses,
    "bus/message"; time_s counts from the session's first raw frame (any bus). The session
    is decoded in time-ordered slices (`rigval.acquisition.session_samples.iter_decoded`)."""
    from rigval.acquisition.session_files import open_session

    session = open_session(path)
    dbcs = _session_dbcs(session, bus, db)
    parts: dict[str, dict[str, list]] = {name: {} for name in dbcs}
    first_ns = None
    for frames, decoded in iter_decoded(session, dbcs):
        first_ns = int(frames.timestamp_ns[0]) if first_ns is None else first_ns
        for name, messages in decoded.items():
            for message, m in messages.items():
                parts[name].setdefault(message, []).append(m)
    out: dict[str, pd.DataFrame] = {}
    for name, messages in parts.items():
        joined = {k: _joined_message(v) for k, v in messages.items()}
        prefix = f"{name}/" if len(dbcs) > 1 else ""
        out.update({prefix + k: v for k, v in _tables(joined, first_ns or 0).items()})
    return out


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
