"""RawFrames.take / RawFrames.concat keep every column (hardware timestamps included), and
the recording writer's row selections keep them on the way to the file."""

from dataclasses import fields

import numpy as np
import pytest

from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_reader import read_raw
from rigval.acquisition.recording_writer import RecordingWriter
from tests.acquisition.format_suite import assert_frames_equal, random_frames

ROW_FIELDS = [f.name for f in fields(RawFrames) if f.name != "bus_names"]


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
        np.testing.assert_array_equal(getattr(got, name), getattr(frames, name)[rows], name)
    assert got.bus_names == frames.bus_names and got.bus_names is not frames.bus_names


def test_take_without_device_timestamps_keeps_none(frames):
    frames.device_timestamp_ns = None
    assert frames.take(slice(0, 10)).device_timestamp_ns is None


def test_concat_of_parts_gives_back_every_column(frames):
    # the middle part holds only frames of up to 8 bytes, stored 8 wide: padded back
    short = np.flatnonzero(frames.length <= 8)
    middle = frames.take(short[(short >= 100) & (short < 300)])
    middle.data = np.ascontiguousarray(middle.data[:, :8])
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
