"""Vectorised DBC decoding of raw CAN frames, equal to cantools' `Message.decode(data,
decode_choices=False, allow_truncated=True)` for every signal of every frame.

All frames of one message are gathered into an (n, words) array of 64-bit words (little- and
big-endian views) and each signal is cut out with a shift and a mask for all frames at once:
no per-frame Python. A signal is absent in a frame whose multiplexer selects another page or
whose payload is too short to hold it. Values keep cantools' types: int64 (uint64 for a
full-range unsigned 64-bit signal) when the scaled value is an integer, float64 otherwise;
value tables stay integer codes. Used by the decoded layer, the live view and the analysis.
"""

from dataclasses import dataclass

import numpy as np
from cantools.database.can import Database
from cantools.database.can import Signal as DbcSignal

from rigval.acquisition.payload_bytes import words_at
from rigval.acquisition.raw_frames import FLAG_ERROR, FLAG_EXTENDED, FLAG_REMOTE, RawFrames
from rigval.base.errors import RigvalError

_U64 = np.uint64


def _integer_valued(sig: DbcSignal) -> bool:
    """True when the signal's physical value is an integer (cantools returns an int)."""
    return not sig.is_float and float(sig.scale).is_integer() and float(sig.offset).is_integer()


def signal_kind(sig: DbcSignal) -> str:
    """How a DBC signal resamples: "enum" (value table), "int" (integer steps) or "float"."""
    if sig.choices:
        return "enum"
    return "int" if _integer_valued(sig) else "float"


@dataclass
class DecodedMessage:
    """Signals of one DBC message over its frames, in time order.

    values: per signal, cantools' value for every frame (meaningful only where present);
    present: per signal, a bool mask of the frames carrying it, or None for all of them;
    truncated: a bool mask of the frames too short for a signal of their multiplexer page
    (the undecodable frames: decoded without it), or None for none.
    """

    name: str
    timestamp_ns: np.ndarray
    values: dict[str, np.ndarray]
    present: dict[str, np.ndarray | None]
    truncated: np.ndarray | None = None

    def floats(self, signal: str) -> np.ndarray:
        """The signal as float64, NaN in frames that do not carry it."""
        values = self.values[signal].astype(np.float64, copy=False)
        mask = self.present[signal]
        return values if mask is None else np.where(mask, values, np.nan)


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
    integer_valued: bool
    last_byte: int  # the frame must hold this byte for the signal to be present
    mux_parent: str | None
    mux_ids: frozenset


def _compile_signal(sig: DbcSignal) -> _SignalCodec:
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
    return _SignalCodec(
        name=sig.name,
        word=word,
        spans_two_words=two,
        shift=shift,
        length=length,
        big_endian=sig.byte_order != "little_endian",
        signed=sig.is_signed,
        is_float=sig.is_float,
        scale=sig.scale,
        offset=sig.offset,
        integer_valued=_integer_valued(sig),
        last_byte=last_byte,
        mux_parent=sig.multiplexer_signal,
        mux_ids=frozenset(sig.multiplexer_ids or ()),
    )


@dataclass(frozen=True)
class _MessageCodec:
    name: str
    key: int
    n_words: int
    n_bytes: int  # a frame of this many bytes holds every signal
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


def _compile_database(db: Database) -> list[_MessageCodec]:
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
                n_bytes=last + 1,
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


def _decode_message(
    codec: _MessageCodec, timestamp_ns: np.ndarray, le: np.ndarray, lengths: np.ndarray,
    truncation_only: bool = False
) -> DecodedMessage:
    """Signals of one message from its frames' payload as (n, n_words) little-endian words;
    `truncation_only`: values of the multiplexers only, for the `truncated` mask."""
    be = le.byteswap() if any(s.big_endian for s in codec.signals) else le
    values: dict[str, np.ndarray] = {}
    present_of: dict[str, np.ndarray | None] = {}
    truncated = None
    multiplexers = {s.mux_parent for s in codec.signals}
    # only frames shorter than the message's bytes can miss a signal for lack of bytes
    any_short = bool((lengths < codec.n_bytes).any())
    for s in codec.signals:
        if truncation_only and s.name not in multiplexers:
            value = None
        else:
            value = _physical(s, _raw_bits(s, le, be))
        fits = None
        if any_short:
            fits = lengths > s.last_byte
            fits = None if fits.all() else fits
        present = fits
        if s.mux_parent is not None:  # the frames whose multiplexer page carries s
            sel = np.isin(values[s.mux_parent], np.fromiter(s.mux_ids, dtype=np.int64))
            parent_present = present_of[s.mux_parent]
            if parent_present is not None:
                sel &= parent_present
            present = sel if fits is None else (fits & sel)
        if fits is not None:
            cut = ~fits if s.mux_parent is None else (sel & ~fits)
            truncated = cut if truncated is None else (truncated | cut)
        present_of[s.name] = present
        if value is not None:
            values[s.name] = value
    return DecodedMessage(codec.name, timestamp_ns, values, present_of, truncated)


def _frame_keys(arbitration_id: np.ndarray, flags: np.ndarray, keep: np.ndarray) -> np.ndarray:
    keys = arbitration_id.astype(np.uint32) | ((flags & FLAG_EXTENDED).astype(np.uint32) << 31)
    return np.where(keep, keys, np.uint32(0x7FFFFFFF))  # no 29-bit id reaches this key


def _decode_all(db: Database, frames: RawFrames, keys: np.ndarray, truncation_only: bool = False
                ) -> dict[str, DecodedMessage]:
    """Each DBC message of `db` decoded from the frames whose key is its key."""
    out = {}
    for codec in _compile_database(db):
        idx = np.flatnonzero(keys == codec.key)
        lengths = frames.length[idx]
        if idx.size == 0 or (truncation_only and not (lengths < codec.n_bytes).any()):
            continue
        ts = frames.timestamp_ns[idx]
        if ts.size > 1 and not bool((ts[1:] >= ts[:-1]).all()):
            order = np.argsort(ts, kind="stable")
            idx, ts, lengths = idx[order], ts[order], lengths[order]
        words = words_at(frames.payload, frames.offset[idx], lengths, codec.n_words)
        out[codec.name] = _decode_message(codec, ts, words, lengths, truncation_only)
    return out


def decode_frames(
    frames: RawFrames, db: Database, *, bus: str | None = None
) -> dict[str, DecodedMessage]:
    """Decode every frame that matches a DBC message (ID and standard/extended format),
    keyed by message name. Remote and error frames are skipped; `bus` restricts to one bus."""
    return _decode_frames(frames, db, bus, truncation_only=False)


def _decode_frames(frames: RawFrames, db: Database, bus: str | None, truncation_only: bool
                   ) -> dict[str, DecodedMessage]:
    keep = (frames.flags & (FLAG_REMOTE | FLAG_ERROR)) == 0
    if bus is not None:
        if bus not in frames.bus_names:
            raise RigvalError(f"no bus {bus!r} in the recording (has {frames.bus_names})")
        keep &= frames.bus == frames.bus_names.index(bus)
    keys = _frame_keys(frames.arbitration_id, frames.flags, keep)
    return _decode_all(db, frames, keys, truncation_only)


def message_keys(db: Database) -> dict[int, str]:
    """Frame key (ID | extended bit 31) -> name of each DBC message the decoder decodes."""
    return {_frame_key(m.frame_id, m.is_extended_frame): m.name for m in db.messages
            if not m.is_container}


def data_frame_keys(frames: RawFrames) -> dict[int, int]:
    """Frame key (ID | extended bit 31) -> number of data frames (not remote, not error)."""
    keep = (frames.flags & (FLAG_REMOTE | FLAG_ERROR)) == 0
    keys, counts = np.unique(_frame_keys(frames.arbitration_id, frames.flags, keep)[keep],
                             return_counts=True)
    return dict(zip(keys.tolist(), counts.tolist(), strict=True))


def count_undecodable(frames: RawFrames, db: Database,
                      decoded: dict[str, DecodedMessage] | None = None) -> dict[str, int]:
    """Per DBC message, the data frames that do not fit it: too short for a signal of their
    multiplexer page (`decode_frames` gives them without it), or with its ID in the other
    (standard/extended) format, which no message decodes. `decoded`: `decode_frames(frames,
    db)` if already at hand; without it only the multiplexers of short frames are decoded."""
    if decoded is None:
        decoded = _decode_frames(frames, db, None, truncation_only=True)
    out = {name: int(np.count_nonzero(dec.truncated)) for name, dec in decoded.items()
           if dec.truncated is not None and dec.truncated.any()}
    names = message_keys(db)
    for key, count in data_frame_keys(frames).items():
        other = names.get(key ^ (1 << 31))
        if key not in names and other is not None:
            out[other] = out.get(other, 0) + count
    return out
