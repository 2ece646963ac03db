"""Vectorised DBC decoding of raw CAN frames into physical signals, equal to cantools'
`decode_message(..., decode_choices=False)` for every signal of every frame.

All frames of one message ID are gathered into an (n, L) byte array, viewed as 64-bit words
(little- and big-endian), and each signal is cut out with a shift and a mask for all frames
at once: no per-frame Python. A signal is absent (NaN / <NA>) in a frame whose multiplexer
selects another page or whose payload is too short to hold it (cantools' allow_truncated).
Value tables stay integer codes; `value_tables()` gives the labels.
"""

from dataclasses import dataclass
from pathlib import Path

import cantools
import numpy as np
import pandas as pd
from cantools.database.can import Database

from rigval.acquisition.raw_frames import FLAG_ERROR, FLAG_EXTENDED, FLAG_REMOTE, RawFrames
from rigval.base.errors import RigvalError

CANONICAL_ATTRIBUTE = "CanonicalName"  # DBC signal attribute naming the rigval signal
_U64 = np.uint64


@dataclass(frozen=True)
class _SignalCodec:
    name: str
    word: int  # first 64-bit word holding the signal
    spans_two_words: bool
    shift: int  # see _raw_bits
    length: int
    big_endian: bool
    signed: bool
    is_float: bool
    scale: float | int
    offset: float | int
    integer_valued: bool  # physical value is an integer (cantools returns int)
    last_byte: int  # the frame must hold this byte for the signal to be present
    mux_parent: str | None
    mux_ids: frozenset


def _compile_signal(sig) -> _SignalCodec:
    length = sig.length
    if sig.byte_order == "little_endian":
        first = sig.start  # LSB, sequential bit numbering
        word = first // 64
        shift = first - 64 * word
        two = shift + length > 64
        last_byte = (first + length - 1) // 8
    else:
        msb = 8 * (sig.start // 8) + (7 - sig.start % 8)  # big-endian linear bit of the MSB
        end = msb + length  # exclusive
        word = msb // 64
        two = end > 64 * (word + 1)
        # one word: right shift; two words: the bits used of the second word
        shift = 64 * (word + 1) - end if not two else end - 64 * (word + 1)
        last_byte = (end - 1) // 8
    scale, offset = sig.scale, sig.offset
    integer_valued = not sig.is_float and float(scale).is_integer() and float(offset).is_integer()
    return _SignalCodec(
        name=sig.name,
        word=word,
        spans_two_words=two,
        shift=shift,
        length=length,
        big_endian=sig.byte_order != "little_endian",
        signed=sig.is_signed,
        is_float=sig.is_float,
        scale=scale,
        offset=offset,
        integer_valued=integer_valued,
        last_byte=last_byte,
        mux_parent=sig.multiplexer_signal,
        mux_ids=frozenset(sig.multiplexer_ids or ()),
    )


@dataclass(frozen=True)
class _MessageCodec:
    name: str
    key: int
    n_words: int
    signals: tuple[_SignalCodec, ...]  # parents before children


def _ordered(signals: list[_SignalCodec]) -> tuple[_SignalCodec, ...]:
    done: dict[str, _SignalCodec] = {}
    pending = list(signals)
    while pending:
        rest = [s for s in pending if s.mux_parent is not None and s.mux_parent not in done]
        for s in pending:
            if s not in rest:
                done[s.name] = s
        if len(rest) == len(pending):
            raise RigvalError(f"DBC: multiplexer of signal {rest[0].name!r} not found")
        pending = rest
    return tuple(done.values())


def _frame_key(frame_id: int, extended: bool) -> int:
    return int(frame_id) | (1 << 31 if extended else 0)


def compile_database(db: Database) -> list[_MessageCodec]:
    """Per message: its frame key (ID + extended bit) and the compiled signal layouts."""
    codecs = []
    for msg in db.messages:
        if msg.is_container:
            continue
        sigs = _ordered([_compile_signal(s) for s in msg.signals])
        last = max([s.last_byte for s in sigs], default=0)
        codecs.append(
            _MessageCodec(
                name=msg.name,
                key=_frame_key(msg.frame_id, msg.is_extended_frame),
                n_words=last // 8 + 1,
                signals=sigs,
            )
        )
    return codecs


def _mask(length: int) -> np.uint64:
    return _U64((1 << length) - 1) if length < 64 else _U64(0xFFFFFFFFFFFFFFFF)


def _raw_bits(s: _SignalCodec, le: np.ndarray, be: np.ndarray) -> np.ndarray:
    """Unsigned raw bits of one signal for all frames; le/be are (n, words) uint64 views."""
    if not s.big_endian:
        w = le[:, s.word]
        raw = w >> _U64(s.shift)
        if s.spans_two_words:
            raw = raw | (le[:, s.word + 1] << _U64(64 - s.shift))
    elif not s.spans_two_words:
        raw = be[:, s.word] >> _U64(s.shift)
    else:
        raw = (be[:, s.word] << _U64(s.shift)) | (be[:, s.word + 1] >> _U64(64 - s.shift))
    return raw & _mask(s.length) if s.length < 64 else raw


def _physical(s: _SignalCodec, raw: np.ndarray) -> np.ndarray:
    """Scaled value as cantools computes it: int64/uint64 for integer conversions, else float64."""
    if s.is_float:
        value = raw.astype(np.uint32).view(np.float32) if s.length == 32 else raw.view(np.float64)
        with np.errstate(invalid="ignore"):  # signalling NaN payloads
            value = value.astype(np.float64)
        if s.scale == 1 and s.offset == 0:
            return value
        return value * s.scale + s.offset
    if s.signed:
        k = _U64(64 - s.length)
        ints = (raw << k).view(np.int64) >> np.int64(64 - s.length)
    elif s.length == 64 and s.scale == 1 and s.offset == 0:
        return raw  # full-range unsigned 64-bit stays uint64
    else:
        ints = raw.view(np.int64)
    if s.integer_valued:
        if s.scale == 1 and s.offset == 0:
            return ints
        return ints * np.int64(s.scale) + np.int64(s.offset)
    return ints.astype(np.float64) * s.scale + s.offset


def _column(values: np.ndarray, present: np.ndarray | None):
    """A DataFrame column: the values, with absent frames as NaN (float) or <NA> (int)."""
    if present is None:
        return values
    if values.dtype.kind == "f":
        return np.where(present, values, np.nan)
    return pd.arrays.IntegerArray(values, ~present)


def _decode_message(
    codec: _MessageCodec, le: np.ndarray, lengths: np.ndarray
) -> dict[str, np.ndarray]:
    """Signals of one message from its frames' payload as (n, n_words) little-endian words."""
    be = le.byteswap() if any(s.big_endian for s in codec.signals) else le
    out: dict[str, np.ndarray] = {}
    present_of: dict[str, np.ndarray | None] = {}
    values_of: dict[str, np.ndarray] = {}
    # only frames shorter than the message's words can miss a signal for lack of bytes
    any_short = bool((lengths < codec.n_words * 8).any())
    for s in codec.signals:
        value = _physical(s, _raw_bits(s, le, be))
        present = None
        if any_short:
            fits = lengths > s.last_byte
            present = None if fits.all() else fits
        if s.mux_parent is not None:
            parent = values_of[s.mux_parent]
            sel = np.isin(parent, np.fromiter(s.mux_ids, dtype=np.int64))
            parent_present = present_of[s.mux_parent]
            if parent_present is not None:
                sel &= parent_present
            present = sel if present is None else (present & sel)
        present_of[s.name] = present
        values_of[s.name] = value
        out[s.name] = _column(value, present)
    return out


def _matrix_words(data: np.ndarray) -> np.ndarray:
    """(N, W) zero-padded payload bytes as (N, ceil(W/8)) little-endian uint64 words."""
    n, width = data.shape
    if width % 8 or not data.flags.c_contiguous or width == 0:
        padded = np.zeros((n, max(8, -(-width // 8) * 8)), np.uint8)
        padded[:, :width] = data
        data = padded
    return data.view("<u8")


def _words_from_matrix(words: np.ndarray, idx: np.ndarray, n_words: int) -> np.ndarray:
    have = min(n_words, words.shape[1])
    sel = words[idx, :have]
    if have < n_words:
        sel = np.concatenate([sel, np.zeros((idx.size, n_words - have), np.uint64)], axis=1)
    return sel


def _words_from_packed(aligned: np.ndarray, offsets: np.ndarray, n_words: int) -> np.ndarray:
    """Words at (possibly unaligned) byte offsets of a packed payload stream: each is built
    from the two aligned words it straddles. Bytes past a frame's end are garbage, but only
    signals that do not fit the frame (marked absent) can see them."""
    q = offsets >> 3
    r = ((offsets & 7) * 8).astype(np.uint64)
    aligned_only = not r.any()
    out = np.empty((offsets.size, n_words), np.uint64)
    for k in range(n_words):
        lo = aligned[q + k]
        out[:, k] = lo if aligned_only else (lo >> r) | (aligned[q + k + 1] << (np.uint64(64) - r))
    return out


def _frame_keys(arbitration_id: np.ndarray, flags: np.ndarray, keep: np.ndarray) -> np.ndarray:
    keys = arbitration_id.astype(np.uint32) | ((flags & FLAG_EXTENDED).astype(np.uint32) << 31)
    return np.where(keep, keys, np.uint32(0x7FFFFFFF))  # no 29-bit id reaches this key


def _decode_columns(
    db: Database,
    timestamp_ns: np.ndarray,
    keys: np.ndarray,
    lengths: np.ndarray,
    words_of,
    t0_ns: int,
) -> dict[str, pd.DataFrame]:
    out = {}
    for codec in compile_database(db):
        idx = np.flatnonzero(keys == codec.key)
        if idx.size == 0:
            continue
        ts = timestamp_ns[idx]
        if ts.size > 1 and not bool((ts[1:] >= ts[:-1]).all()):
            order = np.argsort(ts, kind="stable")
            idx, ts = idx[order], ts[order]
        columns = _decode_message(codec, words_of(idx, codec.n_words), lengths[idx])
        frame = {"timestamp_ns": ts, "time_s": (ts - t0_ns) / 1e9} | columns
        out[codec.name] = pd.DataFrame(frame, copy=False)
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
    keep = (frames.flags & (FLAG_REMOTE | FLAG_ERROR)) == 0
    if bus is not None:
        if bus not in frames.bus_names:
            raise RigvalError(f"no bus {bus!r} in the recording (has {frames.bus_names})")
        keep &= frames.bus == frames.bus_names.index(bus)
    if t0_ns is None:
        t0_ns = int(frames.timestamp_ns[0]) if len(frames) else 0
    words = _matrix_words(frames.data)
    return _decode_columns(
        db,
        frames.timestamp_ns,
        _frame_keys(frames.arbitration_id, frames.flags, keep),
        frames.length,
        lambda idx, n_words: _words_from_matrix(words, idx, n_words),
        t0_ns,
    )


def decode_blocks(
    blocks: list, db: Database, *, t0_ns: int | None = None
) -> dict[str, pd.DataFrame]:
    """Decode raw blocks of one bus (`rigval.acquisition.recording_reader.read_blocks`) straight
    from their packed payloads, without building the padded (N, 64) byte matrix."""
    blocks = [b for b in blocks if b.length.size]
    if not blocks:
        return {}
    ts = np.concatenate([b.timestamp_ns for b in blocks])
    ids = np.concatenate([b.arbitration_id for b in blocks])
    flags = np.concatenate([b.flags for b in blocks])
    lengths = np.concatenate([b.length for b in blocks])
    packed = np.concatenate([*(b.packed_data for b in blocks), np.zeros(64 + 16, np.uint8)])
    packed = np.concatenate([packed, np.zeros(-packed.size % 8, np.uint8)])
    aligned = packed.view("<u8")
    offsets = np.zeros(lengths.size, np.int64)
    np.cumsum(lengths[:-1], out=offsets[1:])
    keep = (flags & (FLAG_REMOTE | FLAG_ERROR)) == 0
    if t0_ns is None:
        t0_ns = int(ts.min())
    return _decode_columns(
        db,
        ts,
        _frame_keys(ids, flags, keep),
        lengths,
        lambda idx, n_words: _words_from_packed(aligned, offsets[idx], n_words),
        t0_ns,
    )


def recording_dbcs(index) -> dict[str, Database]:
    """Bus name -> Database of the DBC(s) attached for it, from a scanned recording."""
    from rigval.acquisition.recording_reader import bus_dbcs

    return bus_dbcs(index)


def decode_recording(
    path: str | Path, *, bus: str | None = None, db: Database | None = None, index=None
) -> dict[str, pd.DataFrame]:
    """Decode a rigval recording (a truncated one too) with the DBC embedded for each bus
    (or `db`). Keys are message names; with several decoded buses, "bus/message"."""
    from rigval.acquisition import recording_reader as reader

    index = index or reader.scan(path)
    if db is not None:
        buses = [bus] if bus is not None else list(dict.fromkeys(index.raw_channels().values()))
        dbcs = dict.fromkeys(buses, db)
    else:
        dbcs = recording_dbcs(index)
        if bus is not None:
            if bus not in dbcs:
                raise RigvalError(f"{path}: no DBC for bus {bus!r}")
            dbcs = {bus: dbcs[bus]}
    blocks = reader.read_blocks(path, None, index)
    t0_ns = min((int(b.timestamp_ns[0]) for b in blocks if b.length.size), default=0)
    out: dict[str, pd.DataFrame] = {}
    for name, bus_db in dbcs.items():
        decoded = decode_blocks([b for b in blocks if b.bus == name], bus_db, t0_ns=t0_ns)
        prefix = f"{name}/" if len(dbcs) > 1 else ""
        out.update({prefix + k: v for k, v in decoded.items()})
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


def canonical_names(db: Database) -> dict[tuple[str, str], str]:
    """(message, signal) -> canonical rigval name, from the DBC's CanonicalName attribute."""
    out = {}
    for msg in db.messages:
        for sig in msg.signals:
            attrs = getattr(sig.dbc, "attributes", None) or {}
            attr = attrs.get(CANONICAL_ATTRIBUTE)
            if attr is not None and attr.value:
                out[(msg.name, sig.name)] = str(attr.value)
    return out


def value_tables(db: Database) -> dict[tuple[str, str], dict[int, str]]:
    """(message, signal) -> {code: label} for every signal with a value table."""
    return {
        (msg.name, sig.name): {int(k): str(v) for k, v in sig.choices.items()}
        for msg in db.messages
        for sig in msg.signals
        if sig.choices
    }


def canonical_series(
    decoded: dict[str, pd.DataFrame], db: Database
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Canonical name -> (time_s, float values) of the present samples of its DBC signal."""
    out = {}
    for (message, signal), name in canonical_names(db).items():
        df = decoded.get(message)
        if df is None or signal not in df:
            continue
        y = df[signal].to_numpy(dtype=np.float64, na_value=np.nan)
        ok = np.isfinite(y)
        out[name] = (df["time_s"].to_numpy()[ok], y[ok])
    return out


def load_dbc(source: str | Path | bytes) -> Database:
    """A cantools Database from a DBC path or DBC text bytes; RigvalError if it does not parse."""
    try:
        if isinstance(source, bytes):
            return cantools.database.load_string(source.decode("utf-8", "replace"), "dbc")
        return cantools.database.load_file(str(source))
    except (OSError, cantools.database.Error, UnicodeDecodeError, ValueError) as exc:
        raise RigvalError(f"{source if not isinstance(source, bytes) else 'DBC'}: {exc}") from exc
