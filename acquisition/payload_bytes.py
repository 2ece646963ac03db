"""Vectorised byte work on ragged CAN payloads: frames' bytes live in one flat buffer, each
frame at its own offset. Copies go one length class at a time, as whole 8-byte words plus
the few bytes left over, so their cost follows the bytes moved, not frames x widest frame.
"""

import numpy as np

PAD_BYTES = 64  # zero bytes a buffer built by rigval ends with: an 8-byte word can be read
# at any frame's start without a copy (a CAN FD frame is at most 64 bytes)

_LOW_BYTES = np.array([(1 << (8 * k)) - 1 for k in range(8)] + [2**64 - 1], np.uint64)


def byte_words(buffer: np.ndarray) -> np.ndarray | None:
    """A little-endian uint64 view starting at every byte of `buffer` (writable if it is),
    or None when it holds fewer than 8 bytes."""
    buffer = np.ascontiguousarray(buffer, np.uint8)
    if buffer.size < 8:
        return None
    return np.ndarray((buffer.size - 7,), "<u8", buffer, strides=(1,))


def copy_rows(src: np.ndarray, src_start: np.ndarray, dst: np.ndarray,
              dst_start: np.ndarray, length: np.ndarray) -> None:
    """Copy each row's `length[i]` bytes from `src[src_start[i]:]` to `dst[dst_start[i]:]`
    (1-D uint8; `dst` contiguous and writable, rows disjoint in it)."""
    counts = np.bincount(length, minlength=1)
    sizes = (np.flatnonzero(counts[1:]) + 1).tolist()
    src_words, dst_words = byte_words(src), byte_words(dst)
    for size in sizes:
        rows = slice(None) if counts[size] == length.size else np.flatnonzero(length == size)
        s, d = src_start[rows].astype(np.int64), dst_start[rows].astype(np.int64)
        whole = size // 8
        for k in range(whole):
            dst_words[d + 8 * k] = src_words[s + 8 * k]
        for j in range(8 * whole, size):
            dst[d + j] = src[s + j]


def packed_starts(length: np.ndarray) -> np.ndarray:
    """Where each frame starts when the frames' bytes follow each other (int64)."""
    return np.cumsum(length, dtype=np.int64) - length


def words_at(payload: np.ndarray, offsets: np.ndarray, lengths: np.ndarray,
             n_words: int) -> np.ndarray:
    """(n, n_words) little-endian words of the frames at `offsets`, bytes past a frame's
    length read as zero: the words of a zero-padded payload matrix."""
    if not offsets.size:
        return np.zeros((0, n_words), np.uint64)
    need = int(offsets.max()) + 8 * n_words
    if payload.size < need:  # a buffer without the pad: read from a padded copy
        payload = np.concatenate([payload, np.zeros(need - payload.size, np.uint8)])
    starts = offsets.astype(np.int64, copy=False)
    step, view = 8, None
    if payload.ctypes.data % 8 == 0 and not (starts & 7).any():  # aligned words gather faster
        step, view, starts = 1, payload[:payload.size // 8 * 8].view("<u8"), starts >> 3
    view = byte_words(payload) if view is None else view
    out = np.empty((offsets.size, n_words), np.uint64) if n_words > 1 else None
    shortest, longest = int(lengths.min()), int(lengths.max())
    for k in range(n_words):
        word = view[starts + step * k if k else starts]
        if shortest < 8 * (k + 1):  # some frame ends inside (or before) this word
            word &= (_LOW_BYTES[min(max(shortest - 8 * k, 0), 8)] if shortest == longest else
                     _LOW_BYTES[np.clip(lengths.astype(np.int64) - 8 * k, 0, 8)])
        if out is None:
            return word[:, None]
        out[:, k] = word
    return out
