"""Vectorised byte work on ragged CAN payloads: frames' bytes live in one flat buffer, each
frame at its own offset. Copies go one length class at a time, as whole 8-byte words plus
the few bytes left over, so their cost follows the bytes moved, not frames x widest frame.
"""

import numpy as np

PAD_BYTES = 64  # zero bytes the readers', the logger's and concat's buffers end with: an 8-byte
# word can be read at any frame's start without a copy (a CAN FD frame is at most 64 bytes);
# `words_at` reads a buffer without them (from_matrix's, compact's) from a padded copy

_LOW_BYTES = np.array([(1 << (8 * k)) - 1 for k in range(8)] + [2**64 - 1], np.uint64)


def _byte_words(buffer: np.ndarray) -> np.ndarray | None:
    """A little-endian uint64 view starting at every byte of `buffer` (writable if it is),
    or None when it holds fewer than 8 bytes."""
    buffer = np.ascontiguousarray(buffer, np.uint8)
    if buffer.size < 8:
        return None
    return np.ndarray((buffer.size - 7,), "<u8", buffer, strides=(1,))


def _word_index(buffer: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """A uint64 view of `buffer`, the index in it of the word at each of `starts` and the
    index step of 8 bytes: aligned words (2-3x faster to gather and scatter) when the buffer
    and every start allow, else the view at every byte."""
    buffer = np.ascontiguousarray(buffer, np.uint8)
    words = buffer[:buffer.size // 8 * 8].view("<u8")
    if words.flags.aligned and not (starts & 7).any():
        return words, starts >> 3, 1
    return _byte_words(buffer), starts, 8


def copy_rows(src: np.ndarray, src_start: np.ndarray, dst: np.ndarray,
              dst_start: np.ndarray, length: np.ndarray) -> None:
    """Copy each row's `length[i]` bytes from `src[src_start[i]:]` to `dst[dst_start[i]:]`
    (1-D uint8; `dst` contiguous and writable, rows disjoint in it)."""
    counts = np.bincount(length, minlength=1)
    for size in (np.flatnonzero(counts[1:]) + 1).tolist():
        rows = slice(None) if counts[size] == length.size else np.flatnonzero(length == size)
        s = src_start[rows].astype(np.int64, copy=False)
        d = dst_start[rows].astype(np.int64, copy=False)
        whole = size // 8
        if whole:  # all the whole words of a row in one gather and one scatter
            src_words, si, s_step = _word_index(src, s)
            dst_words, di, d_step = _word_index(dst, d)
            if whole > 1:
                k = np.arange(whole)
                si, di = si[:, None] + s_step * k, di[:, None] + d_step * k
            dst_words[di] = src_words[si]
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
    view, starts, step = _word_index(payload, offsets.astype(np.int64, copy=False))
    k = np.arange(n_words)
    out = view[starts[:, None] + step * k] if n_words > 1 else view[starts][:, None]
    shortest, longest = int(lengths.min()), int(lengths.max())
    if shortest < 8 * n_words:  # some frame ends before its last word: zero what follows
        valid = np.clip((shortest if shortest == longest else
                         lengths.astype(np.int64)[:, None]) - 8 * k, 0, 8)
        out &= _LOW_BYTES[valid]
    return out
