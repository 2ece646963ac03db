"""Decoded CAN signals of a recording or a capture, by DBC signal name: each a time series
in epoch seconds, the form `compare` works on."""

import functools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from cantools.database import Database

from rigval.acquisition.dbc import load_dbc
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.session_files import SessionFiles, open_session
from rigval.acquisition.signal_decoder import decode_frames
from rigval.base.errors import RigvalError


@dataclass
class Signals:
    """Signal name -> (time_s, values): epoch seconds and float64 values of the frames that
    carry it; `origin_s` is time zero of messages and reports (the session's first frame);
    `integer` names the signals whose DBC scaling gives whole numbers (gears, states)."""

    series: dict[str, tuple[np.ndarray, np.ndarray]]
    origin_s: float
    integer: set[str] = field(default_factory=set)
    label: str = ""

    def __contains__(self, name: str) -> bool:
        return name in self.series

    def __getitem__(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        if name not in self.series:
            known = ", ".join(sorted(self.series)) or "none"
            raise RigvalError(f"{self.label or 'signals'}: no signal {name!r} (has: {known})")
        return self.series[name]

    def names(self) -> list[str]:
        return list(self.series)


def as_database(dbc: "str | Path | Database") -> Database:
    """A DBC given as a path, DBC text or a cantools Database."""
    return dbc if isinstance(dbc, Database) else load_dbc(dbc)


def decode_signals(frames: RawFrames, dbcs: Mapping[str, Database], origin_s: float,
                   names: Iterable[str] | None = None, label: str = "") -> Signals:
    """The DBC signals of `frames` (per bus, its DBC): each signal under its own name, and
    under `Message.Signal` too; the first bus and message carrying a name wins. With
    `names`, only the messages holding those signals are decoded."""
    wanted = set(names) if names is not None else None
    series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    integer: set[str] = set()
    for bus, db in dbcs.items():
        keep = _messages_for(db, wanted)
        if not keep:
            continue
        rows = np.isin(frames.arbitration_id, [m.frame_id for m in keep])
        part = frames.take(rows) if not rows.all() else frames
        for message, decoded in decode_frames(part, db, bus=bus).items():
            dbc_message = db.get_message_by_name(message)
            t_s = decoded.timestamp_ns / 1e9
            for sig in dbc_message.signals:
                y = decoded.floats(sig.name)
                ok = np.isfinite(y)
                for key in (sig.name, f"{message}.{sig.name}"):
                    if key not in series and (wanted is None or key in wanted
                                              or sig.name in wanted):
                        series[key] = (t_s[ok], y[ok])
                        if float(sig.scale).is_integer() and float(sig.offset).is_integer():
                            integer.add(key)
    return Signals(series, origin_s, integer, label)


def _messages_for(db: Database, wanted: set[str] | None) -> list:
    if wanted is None:
        return list(db.messages)
    return [m for m in db.messages
            if any(s.name in wanted or f"{m.name}.{s.name}" in wanted for s in m.signals)]


def session_frames(session: SessionFiles, buses: list[str] | None = None) -> RawFrames:
    """Every frame of the session (of `buses`), in time order, in one RawFrames."""
    parts = [p for p in session.iter_frames(buses) if len(p)]
    if not parts:
        raise RigvalError(f"{session.label}: no frames")
    return parts[0] if len(parts) == 1 else RawFrames.concat(parts)


def recording_signals(source: "str | Path | SessionFiles", dbc=None,
                      names: Iterable[str] | None = None) -> Signals:
    """The signals of a recording or session, decoded with its attached DBCs or `dbc`; a
    file read with its own DBC is decoded once per process (tests share a reference)."""
    if isinstance(source, str | Path) and dbc is None and Path(source).is_file():
        path = Path(source).resolve()
        return _cached_signals(str(path), path.stat().st_mtime_ns,
                               None if names is None else tuple(sorted(set(names))))
    return _read_signals(source, dbc, names)


@functools.lru_cache(maxsize=8)
def _cached_signals(path: str, mtime_ns: int, names: tuple[str, ...] | None) -> Signals:
    return _read_signals(path, None, names)


def _read_signals(source, dbc, names) -> Signals:
    session = open_session(source)
    frames = session_frames(session)
    dbcs = dbcs_for(session.bus_dbcs(), frames.bus_names, dbc, session.label)
    return decode_signals(frames, dbcs, float(frames.timestamp_ns[0]) / 1e9, names,
                          session.label)


def dbcs_for(attached: dict[str, Database], buses: list[str], dbc, label: str
              ) -> dict[str, Database]:
    """`dbc` for every bus if given, else the DBCs attached; RigvalError when there is none."""
    if dbc is not None:
        db = as_database(dbc)
        return dict.fromkeys(buses, db)
    if not attached:
        raise RigvalError(f"{label}: no DBC attached: give one (dbc=...)")
    return attached
