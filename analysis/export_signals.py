"""`rigval export --signals`: a recording's decoded physical signals to parquet or CSV.

Long (tidy) without a raster: one row per sample (timestamp_ns, time_s, signal, value), as
decoded. With `raster_s`: one row per raster time and one column per signal, resampled the
asammdf way (rigval.analysis.align): integer/enum signals hold, floats interpolate, gaps stay NaN.
Signals are named `Message.Signal`, or by their canonical rigval name (`names="canonical"`,
signals without one keep `Message.Signal`; names and unit conversions from
rigval.acquisition.signal_map). It lives in the analysis because it resamples
(rigval.analysis.align); the raw-frame export stays in rigval.acquisition.interchange.
"""

import os
from pathlib import Path

import numpy as np
import pandas as pd

from rigval.acquisition.session_files import open_session
from rigval.acquisition.signal_decoder import signal_kind
from rigval.acquisition.signal_map import SignalMap, attached_signal_map, resolve_signals
from rigval.analysis.align import resample_signal
from rigval.analysis.decode import decode_recording
from rigval.base.errors import RigvalError

SUFFIXES = (".parquet", ".csv")


def signal_series(recording, names: str = "dbc", bus: str | None = None,
                  signal_map: SignalMap | None = None
                  ) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, str]]:
    """Column name -> (timestamp_ns, time_s, values, kind) of every decoded signal of a
    recording (a file, a directory / the files of one session, or an opened SessionFiles);
    with canonical names, mapped signals are converted to the canonical unit (`signal_map`
    wins over the recording's attached map)."""
    if names not in ("dbc", "canonical"):
        raise RigvalError(f"names must be 'dbc' or 'canonical', got {names!r}")
    session = open_session(recording)
    dbcs = session.bus_dbcs()
    if not dbcs:
        raise RigvalError(f"{session.label}: no DBC attached, nothing to decode (use rigval "
                          "import --dbc to add one)")
    if bus is not None and bus not in dbcs:
        raise RigvalError(f"{session.label}: no DBC for bus {bus!r} (buses: {', '.join(dbcs)})")
    resolved = {}
    if names == "canonical":
        resolved = resolve_signals(dbcs, signal_map or attached_signal_map(session.first_index))
    out = {}
    for bus_name, db in dbcs.items():
        if bus is not None and bus_name != bus:
            continue
        decoded = decode_recording(session, bus=bus_name, db=db)
        canon = resolved.get(bus_name, {})
        prefix = f"{bus_name}." if len(dbcs) > 1 and bus is None else ""
        for message in db.messages:
            df = decoded.get(message.name)
            if df is None or df.empty:
                continue
            for sig in message.signals:
                y = df[sig.name].to_numpy(dtype=np.float64, na_value=np.nan)
                ok = np.isfinite(y)
                name, values = f"{message.name}.{sig.name}", y[ok]
                source = canon.get((message.name, sig.name))
                if source is not None:
                    name, values = source.canonical, source.apply(values)
                out[prefix + name] = (df["timestamp_ns"].to_numpy()[ok],
                                      df["time_s"].to_numpy()[ok], values, signal_kind(sig))
    if not out:
        raise RigvalError(f"{session.label}: no frame matches the attached DBC")
    return out


def signals_long(series) -> pd.DataFrame:
    """One row per sample, time-sorted: timestamp_ns, time_s, signal, value."""
    parts = [pd.DataFrame({"timestamp_ns": ts, "time_s": t, "signal": name, "value": y})
             for name, (ts, t, y, _) in series.items()]
    df = pd.concat(parts, ignore_index=True)
    df["signal"] = df["signal"].astype("category")
    return df.sort_values(["timestamp_ns", "signal"], kind="stable", ignore_index=True)


def signals_wide(series, raster_s: float) -> pd.DataFrame:
    """One row per raster time (from the first sample), one column per signal."""
    if not (raster_s > 0 and np.isfinite(raster_s)):
        raise RigvalError(f"--raster must be > 0 s, got {raster_s}")
    end = max(float(t[-1]) for _, t, _, _ in series.values())
    grid = np.arange(0.0, end + 0.5 * raster_s, raster_s)
    columns = {"time_s": grid}
    for name, (_, t, y, kind) in series.items():
        columns[name] = resample_signal(t, y, grid, kind)
    return pd.DataFrame(columns)


def export_signals(recording, out: str | Path, raster_s: float | None = None,
                   names: str = "dbc", bus: str | None = None,
                   signal_map: SignalMap | None = None) -> tuple[Path, pd.DataFrame]:
    """Write the decoded signals of `recording` (as `signal_series` takes it) to `out`
    (.parquet or .csv), atomically."""
    out = Path(out)
    if out.suffix.lower() not in SUFFIXES:
        raise RigvalError(f"{out}: signals export writes .parquet or .csv")
    if not out.parent.is_dir():
        raise RigvalError(f"output directory does not exist: {out.parent}")
    series = signal_series(recording, names, bus, signal_map)
    df = signals_long(series) if raster_s is None else signals_wide(series, raster_s)
    part = out.with_name(out.name + ".part")
    try:
        if out.suffix.lower() == ".parquet":
            df.to_parquet(part, index=False)
        else:
            df.to_csv(part, index=False)
        os.replace(part, out)
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    return out, df
