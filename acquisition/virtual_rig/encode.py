"""Vectorised DBC encoding: columns of physical values -> (n, length) payloads.

cantools' `Message.encode` costs ~15 us per frame (a whole NEDC of rig traffic is half a
million frames); this packs every frame of one message at once with numpy, from the
cantools signal layout, a byte at a time (each byte a run of a signal's bits). Quantisation
and bit placement are cantools' own (tests compare every byte with
`Message.encode(..., scaling=True)`).
"""

import numpy as np
from cantools.database.can import Message as DbcMessage


def raw_values(sig, value: np.ndarray) -> np.ndarray:
    """DBC quantisation as cantools does it: clip to the signal's [minimum, maximum], then
    round((value - offset) / scale) half to even (Python's round), kept within its bits."""
    lo = sig.minimum if sig.minimum is not None else -np.inf
    hi = sig.maximum if sig.maximum is not None else np.inf
    raw = np.rint((np.clip(np.asarray(value, np.float64), lo, hi) - sig.offset) / sig.scale)
    bits_lo = -(1 << (sig.length - 1)) if sig.is_signed else 0
    bits_hi = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
    return np.clip(raw, bits_lo, bits_hi).astype(np.int64)


def _bit_positions(sig) -> tuple[np.ndarray, np.ndarray]:
    """Byte index and bit-in-byte of each raw bit j (j = 0 is the LSB)."""
    j = np.arange(sig.length)
    if sig.byte_order == "little_endian":
        linear = sig.start + j  # Intel: sequential bit numbering from the LSB
        return linear // 8, linear % 8
    msb = 8 * (sig.start // 8) + (7 - sig.start % 8)  # Motorola: big-endian linear index
    linear = msb + (sig.length - 1 - j)
    return linear // 8, 7 - linear % 8


def _byte_runs(sig) -> list[tuple[int, int, int, int]]:
    """(byte, first raw bit j, bits, bit-in-byte of j) of each byte the signal touches: in
    either byte order a byte holds consecutive raw bits at consecutive bit positions, so
    each byte is one shift and mask of the raw value."""
    byte, bit = _bit_positions(sig)
    starts = np.flatnonzero(np.diff(byte, prepend=-1) != 0)
    ends = np.append(starts[1:], byte.size)
    return [(int(byte[a]), int(a), int(b - a), int(bit[a])) for a, b in zip(starts, ends,
                                                                           strict=True)]


def encode_columns(message: DbcMessage, physical: dict[str, np.ndarray], n: int) -> np.ndarray:
    """Payloads of n frames of `message`; `physical` maps signal names to n values each.

    A multiplexed signal is written only in frames whose multiplexer value selects it.
    Signals missing from `physical` are sent as raw 0.
    """
    out = np.zeros((n, message.length), np.uint8)
    raws = {s.name: raw_values(s, physical[s.name]) for s in message.signals
            if s.name in physical}
    for sig in message.signals:
        raw = raws.get(sig.name)
        if raw is None:
            continue
        bits = raw.astype(np.uint64) & np.uint64((1 << sig.length) - 1)  # two's complement
        if sig.multiplexer_ids and sig.multiplexer_signal in raws:
            selected = np.isin(raws[sig.multiplexer_signal], list(sig.multiplexer_ids))
            bits = np.where(selected, bits, np.uint64(0))
        for byte, j, count, shift in _byte_runs(sig):
            part = (bits >> np.uint64(j)) & np.uint64((1 << count) - 1)
            out[:, byte] |= (part << np.uint64(shift)).astype(np.uint8)
    return out
