"""`rigval export --signals`: a recording's decoded physical signals to parquet or CSV.

Long (tidy) without a raster: one row per sample (timestamp_ns, time_s, signal, value), as
decoded. With `raster_s`: one row per raster time and one column per signal, resampled the
asammdf way (rigval.analysis.align): integer/enum signals hold, floats interpolate, gaps stay
NaN; a canonical signal by the analysis raster's rule (`rigval.base.signals.resample_kind`),
any other by its DBC kind. The session is read in time-ordered slices, as the analysis reads
it (`rigval.acquisition.session_samples`), whatever order its blocks are stored in.
Signals are named `Message.Signal`, or by their canonical rigval name (`names="canonical"`,
signals without one keep `Message.Signal`; names and unit conversions from
rigval.acquisition.signal_map). It lives in the analysis because it resamples
(rigval.analysis.align); the raw-frame export stays in rigval.acquisition.interchange.
"""

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from rigval.acquisition.session_files import open_session
from rigval.acquisition.session_samples import (
    SampleColumn,
    SampleSlice,
    column_kind,
    iter_samples,
)
from rigval.acquisition.signal_map import (
    SignalMap,
    attached_signal_map,
    resolve_signals,
)
from rigval.analysis.raster import Raster, StreamRaster
from rigval.base.errors import RigvalError

SUFFIXES = (".parquet", ".csv")
# Raw frames decoded at a time: a long export's rows (~5 per frame, ~100 B each while sorted
# and converted to Arrow) stay near 50 MB (UDDS x16: peak 404 MB; 875 MB at 500,000).
SLICE_FRAMES = 100_000


Column = SampleColumn  # one exported signal (`rigval.acquisition.session_samples`)


@dataclass(frozen=True)
class ExportSummary:
    rows: int
    signals: int  # columns with at least one sample


def signal_columns(session, names: str = "dbc", bus: str | None = None,
                   signal_map: SignalMap | None = None) -> list[Column]:
    """Every DBC signal of the session's buses (or of `bus`) as a column: `Message.Signal`,
    or its canonical name where it has one (`signal_map` wins over the attached map);
    prefixed `bus.` when several buses are exported."""
    if names not in ("dbc", "canonical"):
        raise RigvalError(f"names must be 'dbc' or 'canonical', got {names!r}")
    dbcs = session.bus_dbcs()
    if not dbcs:
        raise RigvalError(f"{session.label}: no DBC attached, nothing to decode (use rigval "
                          "import --dbc to add one)")
    if bus is not None and bus not in dbcs:
        raise RigvalError(f"{session.label}: no DBC for bus {bus!r} (buses: {', '.join(dbcs)})")
    resolved = {}
    if names == "canonical":
        resolved = resolve_signals(dbcs, signal_map or attached_signal_map(session.first_index))
    out = []
    for bus_name, db in dbcs.items():
        if bus is not None and bus_name != bus:
            continue
        canon = resolved.get(bus_name, {})
        prefix = f"{bus_name}." if len(dbcs) > 1 and bus is None else ""
        for message in db.messages:
            for sig in message.signals:
                source = canon.get((message.name, sig.name))
                name = source.canonical if source is not None else f"{message.name}.{sig.name}"
                out.append(Column(bus_name, message.name, sig.name, prefix + name,
                                  column_kind(sig, source), source))
    return out


def _samples(session, columns: list[Column], slice_frames: int) -> Iterator[SampleSlice]:
    """The columns' samples of each time-ordered slice of the session (every bus decoded
    with its DBC), as the analysis reads them (`session_samples.iter_samples`)."""
    dbcs = session.bus_dbcs()
    buses = dict.fromkeys(c.bus for c in columns)
    return iter_samples(session, {bus: dbcs[bus] for bus in buses}, columns, slice_frames)


class _TableWriter:
    """Rows appended to a .parquet (row groups) or .csv file as they come."""

    def __init__(self, path: Path, parquet: bool):
        self.path, self.parquet = path, parquet
        self._writer = None
        self.rows = 0

    def write(self, df: pd.DataFrame) -> None:
        if self.parquet:
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.Table.from_pandas(df, preserve_index=False)
            if self._writer is None:
                self._writer = pq.ParquetWriter(self.path, table.schema)
            self._writer.write_table(table)
        else:
            df.to_csv(self.path, mode="a" if self.rows else "w", header=not self.rows,
                      index=False)
        self.rows += len(df)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()


def _long_rows(samples, first_ns: int, categories: list[str]) -> pd.DataFrame:
    parts = [pd.DataFrame({"timestamp_ns": ts, "signal": c.name, "value": y})
             for c, ts, y in samples]
    df = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(
        {"timestamp_ns": np.empty(0, np.int64), "signal": [], "value": np.empty(0)})
    df["signal"] = pd.Categorical(df["signal"], categories=categories)
    df.insert(1, "time_s", (df["timestamp_ns"].to_numpy() - first_ns) / 1e9)
    return df.sort_values(["timestamp_ns", "signal"], kind="stable", ignore_index=True)


def _write_long(session, columns: list[Column], writer: _TableWriter, slice_frames: int) -> int:
    """One row per sample, time-sorted, slice by slice (the slices follow each other in
    time); rows at a slice's last frame time wait for the next slice (frames of that same
    time may follow). Returns the signals."""
    categories = sorted({c.name for c in columns})
    seen: set[str] = set()
    first_ns, carry = None, None
    for piece in _samples(session, columns, slice_frames):
        first_ns = piece.first_ns if first_ns is None else first_ns  # time_s: from the first frame
        seen.update(c.name for c, _, _ in piece.samples)
        rows = _long_rows(piece.samples, first_ns, categories)
        if carry is not None:
            rows = pd.concat([carry, rows], ignore_index=True).sort_values(
                ["timestamp_ns", "signal"], kind="stable", ignore_index=True)
        later = rows["timestamp_ns"].to_numpy() >= piece.last_ns
        carry = rows[later]
        if not later.all():
            writer.write(rows[~later])
    if carry is not None and len(carry):
        writer.write(carry.reset_index(drop=True))
    return len(seen)


def _raster(session, columns: list[Column], raster_s: float, group_frames: int) -> Raster:
    """The columns on the raster from the session's first frame."""
    stream = None
    for piece in _samples(session, columns, group_frames):
        stream = stream or StreamRaster({c.name: c.kind for c in columns}, dt_s=raster_s,
                                        origin=piece.first_ns)
        for c, ts, y in piece.samples:
            stream.add(c.name, ts, y)
    if stream is None:
        raise RigvalError(f"{session.label}: no frames to export")
    return stream.finish()


def _write_wide(session, columns: list[Column], raster_s: float, writer: _TableWriter,
                slice_frames: int) -> int:
    """One row per raster time from the session's first frame, one column per signal,
    rastered while decoding."""
    raster = _raster(session, columns, raster_s, slice_frames)
    names = [n for n in dict.fromkeys(c.name for c in columns) if raster.samples.get(n)]
    writer.write(pd.DataFrame({"time_s": raster.time_s} | {n: raster.columns[n] for n in names}))
    return len(names)


def export_signals(recording, out: str | Path, raster_s: float | None = None,
                   names: str = "dbc", bus: str | None = None,
                   signal_map: SignalMap | None = None) -> tuple[Path, ExportSummary]:
    """Write the decoded signals of `recording` (a file, a directory / the files of one
    session, or an opened SessionFiles) to `out` (.parquet or .csv), atomically, decoding
    a slice of the session at a time: memory follows a slice (long) or the raster (wide)."""
    out = Path(out)
    if out.suffix.lower() not in SUFFIXES:
        raise RigvalError(f"{out}: signals export writes .parquet or .csv")
    if not out.parent.is_dir():
        raise RigvalError(f"output directory does not exist: {out.parent}")
    if raster_s is not None and not (raster_s > 0 and np.isfinite(raster_s)):
        raise RigvalError(f"--raster must be > 0 s, got {raster_s}")
    session = open_session(recording)
    columns = signal_columns(session, names, bus, signal_map)
    part = out.with_name(out.name + ".part")

    writer = _TableWriter(part, out.suffix.lower() == ".parquet")
    try:
        try:
            if raster_s is None:
                signals = _write_long(session, columns, writer, SLICE_FRAMES)
            else:
                signals = _write_wide(session, columns, raster_s, writer, SLICE_FRAMES)
        finally:
            writer.close()
        if not signals:
            raise RigvalError(f"{session.label}: no frame matches the attached DBC")
        os.replace(part, out)
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    return out, ExportSummary(writer.rows, signals)
