"""Vectorised DBC decoding: RawFrames -> per-message signal columns, equal to cantools'.

cantools decodes one frame in ~2 us; here each signal of a message is extracted for all its
frames with a few numpy operations (shift, mask, sign, scale), so decoding at logging time
costs little. Signal layouts come from the cantools Database (no DBC parsing here).
"""

from dataclasses import dataclass

import numpy as np
from cantools.database.can import Database
from cantools.database.can import Message as DbcMessage

from rigval.acquisition.raw_frames import FLAG_ERROR, FLAG_EXTENDED, FLAG_REMOTE, RawFrames


@dataclass
class DecodedMessage:
    """Signals of one DBC message over its frames: NaN where a multiplexed signal is absent."""

    name: str
    timestamp_ns: np.ndarray
    signals: dict[str, np.ndarray]
    present: dict[str, np.ndarray]  # per signal: bool mask, True where the frame carries it


def _extract_raw(data: np.ndarray, start: int, length: int, big_endian: bool) -> np.ndarray:
    """Unsigned raw bits of one signal from (N, W) uint8 rows, as uint64."""
    if big_endian:
        msb = (start // 8) * 8 + (7 - start % 8)  # linear big-endian bit index of the MSB
        lo_byte, hi_byte = msb // 8, (msb + length - 1) // 8
        shift = (hi_byte + 1) * 8 - (msb + length)
        if hi_byte - lo_byte + 1 > 8:  # > 57 bits straddling 9 bytes: rare, use Python ints
            return _extract_slow(data, lo_byte, hi_byte, True, shift, length)
        acc = np.zeros(data.shape[0], np.uint64)
        for b in range(lo_byte, hi_byte + 1):
            acc = (acc << np.uint64(8)) | data[:, b].astype(np.uint64)
        acc >>= np.uint64(shift)
    else:
        lo_byte, hi_byte = start // 8, (start + length - 1) // 8
        if hi_byte - lo_byte + 1 > 8:
            return _extract_slow(data, lo_byte, hi_byte, False, start % 8, length)
        acc = np.zeros(data.shape[0], np.uint64)
        for k, b in enumerate(range(lo_byte, hi_byte + 1)):
            acc |= data[:, b].astype(np.uint64) << np.uint64(8 * k)
        acc >>= np.uint64(start % 8)
    if length < 64:
        acc &= np.uint64((1 << length) - 1)
    return acc


class _Words:
    """64-bit little/big-endian words of the payload rows at a byte offset, built once."""

    def __init__(self, data: np.ndarray):
        self.data = data
        self._cache: dict[tuple[int, str], np.ndarray] = {}

    def get(self, byte: int, order: str) -> np.ndarray:
        key = (byte, order)
        word = self._cache.get(key)
        if word is None:
            rows = np.ascontiguousarray(self.data[:, byte:byte + 8])
            word = rows.view(order + "u8").ravel().astype(np.uint64)
            self._cache[key] = word
        return word


def _extract(words: _Words, start: int, length: int, big_endian: bool) -> np.ndarray:
    """Raw bits via one 64-bit word when the signal fits in one (the common case)."""
    width = words.data.shape[1]
    mask = np.uint64((1 << length) - 1) if length < 64 else np.uint64(0xFFFFFFFFFFFFFFFF)
    if big_endian:
        msb = (start // 8) * 8 + (7 - start % 8)
        byte = min(msb // 8, max(width - 8, 0))
        end_bit = msb + length - 8 * byte  # bits from the word's MSB to the signal's LSB
        if width >= 8 and msb >= 8 * byte and end_bit <= 64:
            return (words.get(byte, ">") >> np.uint64(64 - end_bit)) & mask
    else:
        byte = min(start // 8, max(width - 8, 0))
        shift = start - 8 * byte
        if width >= 8 and shift >= 0 and shift + length <= 64:
            return (words.get(byte, "<") >> np.uint64(shift)) & mask
    return _extract_raw(words.data, start, length, big_endian)


def _extract_slow(data, lo_byte, hi_byte, big_endian, shift, length) -> np.ndarray:
    chunk = data[:, lo_byte:hi_byte + 1]
    order = "big" if big_endian else "little"
    mask = (1 << length) - 1
    vals = [(int.from_bytes(bytes(row), order) >> shift) & mask for row in chunk]
    return np.array(vals, dtype=np.uint64)


def _physical(raw: np.ndarray, signal) -> np.ndarray:
    if signal.is_float:
        kind = np.float32 if signal.length == 32 else np.float64
        uint = np.uint32 if signal.length == 32 else np.uint64
        values = raw.astype(uint).view(kind).astype(np.float64)
    elif signal.is_signed:
        n = signal.length
        values = raw.astype(np.int64)
        if n < 64:
            values = np.where(values >= (1 << (n - 1)), values - (1 << n), values)
        values = values.astype(np.float64)
    else:
        values = raw.astype(np.float64)
    return values * float(signal.scale) + float(signal.offset)


class FrameDecoder:
    """Decodes the frames of the DBC's messages, matched by arbitration ID and frame format."""

    def __init__(self, db: Database):
        self.db = db
        self._messages: dict[tuple[int, bool], DbcMessage] = {
            (m.frame_id, bool(m.is_extended_frame)): m for m in db.messages
        }

    @property
    def messages(self) -> list[DbcMessage]:
        return list(self.db.messages)

    def decode(self, frames: RawFrames) -> dict[str, DecodedMessage]:
        """Decode every frame of a DBC message (data frames, long enough); key: message name."""
        if len(frames) == 0:
            return {}
        usable = (frames.flags & (FLAG_REMOTE | FLAG_ERROR)) == 0
        extended = (frames.flags & FLAG_EXTENDED) != 0
        out: dict[str, DecodedMessage] = {}
        ids = frames.arbitration_id
        for (frame_id, is_ext), message in self._messages.items():
            rows = np.flatnonzero((ids == frame_id) & (extended == is_ext) & usable
                                  & (frames.length >= message.length))
            if rows.size:
                out[message.name] = self.decode_rows(message, frames.timestamp_ns[rows],
                                                     frames.data[rows])
        return out

    def decode_rows(self, message: DbcMessage, timestamp_ns: np.ndarray,
                    data: np.ndarray) -> DecodedMessage:
        """Decode (N, W) payload rows of one message."""
        if data.shape[1] < message.length:
            data = np.pad(data, ((0, 0), (0, message.length - data.shape[1])))
        values: dict[str, np.ndarray] = {}
        present: dict[str, np.ndarray] = {}
        raw_by_name: dict[str, np.ndarray] = {}
        words = _Words(data)
        for sig in message.signals:
            raw = _extract(words, sig.start, sig.length, sig.byte_order == "big_endian")
            raw_by_name[sig.name] = raw
            values[sig.name] = _physical(raw, sig)
        for sig in message.signals:
            present[sig.name] = self._presence(message, sig, raw_by_name, present)
            if sig.multiplexer_ids:
                values[sig.name] = np.where(present[sig.name], values[sig.name], np.nan)
        return DecodedMessage(message.name, timestamp_ns, values, present)

    def _presence(self, message, sig, raw_by_name, present) -> np.ndarray:
        n = next(iter(raw_by_name.values())).shape[0]
        if not sig.multiplexer_ids:
            return np.ones(n, bool)
        mux = sig.multiplexer_signal
        mux_present = present.get(mux)
        if mux_present is None:
            mux_sig = message.get_signal_by_name(mux)
            mux_present = self._presence(message, mux_sig, raw_by_name, present)
        return mux_present & np.isin(raw_by_name[mux], np.array(sig.multiplexer_ids, np.uint64))
