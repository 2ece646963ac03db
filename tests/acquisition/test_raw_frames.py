"""RawFrames.take / RawFrames.concat keep every column (hardware timestamps included) and
every frame's bytes, the ragged payload reads back as the zero-padded matrix, and the
recording writer's row selections keep them on the way to the file."""

from dataclasses import fields

import numpy as np
import pytest

from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_reader import read_raw
from rigval.acquisition.recording_writer import RecordingWriter
from tests.acquisition.format_suite import assert_frames_equal, random_frames

# the per-row columns, the payload compared as the zero-padded matrix
ROW_FIELDS = [f.name for f in fields(RawFrames)
              if f.name not in ("bus_names", "payload", "offset")] + ["data"]


@pytest.fixture
def frames() -> RawFrames:
    return random_frames(500, seed=11, buses=("can0", "can1", "fd_bus"), device=True)


def test_every_column_of_the_test_frames_is_filled(frames):
    """The checks below cover every column only if the test frames carry all of them."""
    assert "device_timestamp_ns" in ROW_FIELDS
    assert all(getattr(frames, name) is not None for name in ROW_FIELDS)


@pytest.mark.parametrize("rows", [
    np.array([499, 0, 7, 7, 123]),
    "mask",
    slice(100, 400, 3),
])
def test_take_keeps_every_column(frames, rows):
    if isinstance(rows, str):
        rows = (frames.flags & 1) == 0
    got = frames.take(rows)
    for name in ROW_FIELDS:
        want = getattr(frames, name)[rows]
        if name == "data":  # as wide as the widest frame taken
            want = want[:, :int(got.length.max())]
        np.testing.assert_array_equal(getattr(got, name), want, name)
    assert got.bus_names == frames.bus_names and got.bus_names is not frames.bus_names
    assert got.payload is frames.payload  # rows moved, not bytes


def test_take_without_device_timestamps_keeps_none(frames):
    frames.device_timestamp_ns = None
    assert frames.take(slice(0, 10)).device_timestamp_ns is None


def test_concat_of_parts_gives_back_every_column(frames):
    # the middle part holds only frames of up to 8 bytes, stored 8 wide: padded back
    short = np.flatnonzero(frames.length <= 8)
    middle = frames.take(short[(short >= 100) & (short < 300)])
    middle = RawFrames.from_matrix(*(getattr(middle, f) for f in (
        "timestamp_ns", "arbitration_id", "flags", "dlc", "length")), middle.data[:, :8],
        middle.bus, middle.bus_names, middle.device_timestamp_ns)
    rest = np.setdiff1d(np.arange(100, 300), short)
    parts = [frames.take(slice(0, 100)), middle, frames.take(rest), frames.take(slice(300, 500))]
    order = np.concatenate([np.arange(100), short[(short >= 100) & (short < 300)], rest,
                            np.arange(300, 500)])
    got = RawFrames.concat(parts)
    for name in ROW_FIELDS:
        np.testing.assert_array_equal(getattr(got, name), getattr(frames, name)[order], name)
    assert got.bus_names == frames.bus_names


def test_concat_merges_bus_names_and_renumbers_buses():
    a = random_frames(50, seed=1, buses=("can1",), device=True)
    b = random_frames(40, seed=2, buses=("can0", "can1"))
    got = RawFrames.concat([a, b])
    assert got.bus_names == ["can1", "can0"]
    names = [got.bus_names[i] for i in got.bus]
    assert names == ["can1"] * 50 + [b.bus_names[i] for i in b.bus]
    # b has no hardware timestamps: -1 ("none") for its rows, a's kept
    np.testing.assert_array_equal(got.device_timestamp_ns[:50], a.device_timestamp_ns)
    np.testing.assert_array_equal(got.device_timestamp_ns[50:], np.full(40, -1))


def test_concat_without_device_timestamps_gives_none():
    parts = [random_frames(10, seed=s) for s in range(3)]
    assert RawFrames.concat(parts).device_timestamp_ns is None
    with pytest.raises(ValueError):
        RawFrames.concat([])


def test_payload_reads_as_the_padded_matrix_whatever_its_layout():
    """The same frames stored packed, in a matrix, permuted, or sharing a buffer with others
    give one matrix, one packed byte string, and the decoder's words of a padded matrix."""
    from rigval.acquisition.payload_bytes import words_at

    rng = np.random.default_rng(5)
    n = 400
    length = rng.choice([0, 1, 3, 8, 12, 20, 64], n).astype(np.uint8)
    matrix = np.zeros((n, 64), np.uint8)
    for i, size in enumerate(length):
        matrix[i, :size] = rng.integers(0, 256, size)
    cols = (np.arange(n, dtype=np.int64), np.arange(n, dtype=np.uint32), np.zeros(n, np.uint8),
            length, length)
    base = RawFrames.from_matrix(*cols, matrix, np.zeros(n, np.uint16), ["can0"])
    packed = b"".join(matrix[i, :size].tobytes() for i, size in enumerate(length))
    assert base.packed().tobytes() == packed
    order = rng.permutation(n)
    layouts = [base.compact(), base.take(order).take(np.argsort(order)),
               RawFrames.concat([base.take(slice(0, 150)), base.take(slice(150, None))])]
    for frames in layouts:
        np.testing.assert_array_equal(frames.data, matrix)
        assert frames.packed().tobytes() == packed
        words = np.zeros((n, 9), np.uint64)
        words[:, :8] = matrix.view("<u8")
        np.testing.assert_array_equal(words_at(frames.payload, frames.offset, length, 9), words)
    # a buffer with no pad after its last frame is read as if it had one
    last = base.take(slice(n - 1, n)).compact()
    np.testing.assert_array_equal(words_at(last.payload, last.offset, last.length, 8),
                                  matrix[-1:].view("<u8"))


def test_from_matrix_refuses_a_frame_wider_than_the_matrix():
    with pytest.raises(ValueError, match="9 bytes in a 8-wide"):
        RawFrames.from_matrix(np.zeros(1, np.int64), np.zeros(1, np.uint32), np.zeros(1, np.uint8),
                              np.full(1, 9, np.uint8), np.full(1, 9, np.uint8),
                              np.zeros((1, 8), np.uint8), np.zeros(1, np.uint16))


def test_writer_selections_keep_hardware_timestamps(tmp_path, frames):
    """write_frames splits several buses by row selection: each bus's frames reach the file
    with their hardware timestamps, and the caller's frames are left as they were."""
    path = tmp_path / "dev.mcap"
    bus_before = frames.bus.copy()
    with RecordingWriter(path) as writer:
        for name in frames.bus_names:
            writer.add_bus(name)
        writer.write_frames(frames)
    assert frames.bus_names == ["can0", "can1", "fd_bus"]
    np.testing.assert_array_equal(frames.bus, bus_before)
    back = read_raw(path)
    for index, name in enumerate(frames.bus_names):
        want = frames.take(frames.bus == index)
        got = back.take(back.bus == back.bus_names.index(name))
        assert_frames_equal(got, want, check_buses=False, check_device_timestamps=True)
