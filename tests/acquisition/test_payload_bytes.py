"""Property-based: the ragged payload's byte kernels (acquisition/payload_bytes.py) agree with
a per-frame Python reference, whatever the frame lengths, the buffer's layout (packed,
permuted, with gaps, unaligned, without a pad) and the words asked for. A quick budget runs
in the normal suite, a large one under fuzz."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigval.acquisition.payload_bytes import copy_rows, packed_starts, words_at
from rigval.acquisition.raw_frames import FD_DLC_TO_LEN, RawFrames

BUDGETS = [pytest.param(60, id="quick"), pytest.param(2000, id="many", marks=pytest.mark.fuzz)]
SIZES = sorted(set(range(9)) | set(FD_DLC_TO_LEN.tolist()))
ALIGNED_SIZES = [n for n in SIZES if n % 8 == 0]


@st.composite
def layouts(draw):
    """(frame bytes, buffer, offsets): the frames placed in a buffer in a drawn order, with
    drawn gaps of junk between them, a drawn lead (unaligned starts) and maybe no pad; or
    all of them whole 8-byte words (the kernels' aligned path)."""
    aligned = draw(st.booleans())
    lengths = draw(st.lists(st.sampled_from(ALIGNED_SIZES if aligned else SIZES), max_size=60))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    unit = 8 if aligned else 1
    frames = [rng.integers(0, 256, n, dtype=np.uint8) for n in lengths]
    order = rng.permutation(len(frames)) if draw(st.booleans()) else np.arange(len(frames))
    gaps = unit * (rng.integers(0, 9, len(frames)) if draw(st.booleans())
                   else np.zeros(len(frames), int))
    parts = [rng.integers(0, 256, 0 if aligned else draw(st.integers(0, 7)), dtype=np.uint8)]
    offsets, at = {}, parts[0].size
    for i, gap in zip(order.tolist(), gaps.tolist(), strict=True):
        parts.append(rng.integers(0, 256, gap, dtype=np.uint8))
        offsets[i] = at + gap
        parts.append(frames[i])
        at += gap + frames[i].size
    if draw(st.booleans()):
        parts.append(rng.integers(0, 256, 64, dtype=np.uint8))  # junk after the last frame
    buffer = np.concatenate(parts)
    return frames, buffer, np.array([offsets[i] for i in range(len(frames))], np.int64)


def _matrix(frames: list[np.ndarray], width: int) -> np.ndarray:
    out = np.zeros((len(frames), width), np.uint8)
    for i, f in enumerate(frames):
        out[i, :f.size] = f
    return out


@pytest.mark.parametrize("examples", BUDGETS)
def test_kernels_match_a_per_frame_reference(examples):
    @settings(max_examples=examples, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(layout=layouts(), n_words=st.integers(1, 9))
    def check(layout, n_words):
        frames, buffer, offsets = layout
        length = np.array([f.size for f in frames], np.uint8)
        packed = b"".join(f.tobytes() for f in frames)
        out = np.full(len(packed) + 3, 0xAA, np.uint8)
        copy_rows(buffer, offsets, out, packed_starts(length), length)
        assert out[:len(packed)].tobytes() == packed and (out[len(packed):] == 0xAA).all()
        width = max(8 * n_words, -(-int(length.max(initial=0)) // 8) * 8)
        want = _matrix(frames, width).view("<u8").reshape(len(frames), width // 8)[:, :n_words]
        np.testing.assert_array_equal(words_at(buffer, offsets, length, n_words), want)
        raw = RawFrames(np.zeros(len(frames), np.int64), np.zeros(len(frames), np.uint32),
                        np.zeros(len(frames), np.uint8), length, length, buffer, offsets,
                        np.zeros(len(frames), np.uint16), ["can0"])
        assert raw.packed().tobytes() == packed
        np.testing.assert_array_equal(raw.data, _matrix(frames, int(length.max(initial=0))))

    check()
