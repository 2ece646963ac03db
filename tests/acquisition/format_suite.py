"""One round-trip suite for every CAN file format rigval reads or writes.

Like python-can's `test/logformats_test.py`: a format subclasses `FormatRoundTrip`, says
what it can store through capability flags, and implements `write`/`read` on `RawFrames`.
The suite then checks a bit-exact round trip of random frames of every kind the format
supports. (Formats added later - BLF, ASC, log, CSV, MF4 - subclass it the same way.)
"""

import numpy as np
import pytest

from rigval.acquisition.raw_frames import (
    FD_DLC_TO_LEN,
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_ESI,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
    RawFrames,
)

START_NS = 1_765_000_000_123_456_789


def random_frames(n: int, *, seed: int = 0, fd: bool = True, remote: bool = True,
                  error: bool = True, extended: bool = True, buses: tuple[str, ...] = ("can0",),
                  step_ns: int = 20_000, min_step_ns: int = 1, device: bool = False
                  ) -> RawFrames:
    """n random frames, time-sorted: classic/FD, base/extended, remote and error frames;
    with `device`, hardware timestamps on the interface's own clock (-1 for a tenth)."""
    rng = np.random.default_rng(seed)
    kind = rng.integers(0, 10, n)
    flags = np.zeros(n, np.uint8)
    is_fd = (kind >= 7) if fd else np.zeros(n, bool)
    is_remote = (kind == 5) if remote else np.zeros(n, bool)
    is_error = (kind == 6) if error else np.zeros(n, bool)
    is_ext = rng.random(n) < 0.4 if extended else np.zeros(n, bool)
    flags |= np.where(is_ext, FLAG_EXTENDED, 0).astype(np.uint8)
    flags |= np.where(is_remote, FLAG_REMOTE, 0).astype(np.uint8)
    flags |= np.where(is_error, FLAG_ERROR, 0).astype(np.uint8)
    flags |= np.where(is_fd, FLAG_FD, 0).astype(np.uint8)
    flags |= np.where(is_fd & (rng.random(n) < 0.7), FLAG_BRS, 0).astype(np.uint8)
    flags |= np.where(is_fd & (rng.random(n) < 0.2), FLAG_ESI, 0).astype(np.uint8)
    ids = np.where(is_ext, rng.integers(0, 1 << 29, n), rng.integers(0, 1 << 11, n))
    dlc = np.where(is_fd, rng.integers(0, 16, n), rng.integers(0, 9, n)).astype(np.uint8)
    length = np.where(is_fd, FD_DLC_TO_LEN[dlc], dlc).astype(np.uint8)
    length[is_remote] = 0
    width = int(length.max()) if n else 0
    data = rng.integers(0, 256, (n, width), dtype=np.uint8)
    data[np.arange(width)[None, :] >= length[:, None]] = 0
    ts = START_NS + np.cumsum(rng.integers(min_step_ns, 2 * step_ns, n)).astype(np.int64)
    bus = rng.integers(0, len(buses), n).astype(np.uint16)
    dev = None
    if device:  # drawn last: the other columns do not depend on it
        dev = 3_600_000_000_123 + np.cumsum(rng.integers(1, 2 * step_ns, n)).astype(np.int64)
        dev[rng.random(n) < 0.1] = -1
    return RawFrames.from_matrix(ts, ids.astype(np.uint32), flags, dlc, length, data, bus, list(buses), dev)


def assert_frames_equal(got: RawFrames, want: RawFrames, timestamp_tolerance_ns: int = 0,
                        check_buses: bool = True, check_device_timestamps: bool = False) -> None:
    assert len(got) == len(want)
    if check_device_timestamps:
        assert (got.device_timestamp_ns is None) == (want.device_timestamp_ns is None)
        if want.device_timestamp_ns is not None:
            np.testing.assert_array_equal(got.device_timestamp_ns, want.device_timestamp_ns)
    if timestamp_tolerance_ns:
        diff = np.abs(got.timestamp_ns - want.timestamp_ns)
        assert int(diff.max(initial=0)) <= timestamp_tolerance_ns
    else:
        np.testing.assert_array_equal(got.timestamp_ns, want.timestamp_ns)
    np.testing.assert_array_equal(got.arbitration_id, want.arbitration_id)
    np.testing.assert_array_equal(got.flags, want.flags)
    np.testing.assert_array_equal(got.dlc, want.dlc)
    np.testing.assert_array_equal(got.length, want.length)
    width = max(got.data.shape[1], want.data.shape[1])
    pad = lambda d: np.pad(d, ((0, 0), (0, width - d.shape[1])))  # noqa: E731
    np.testing.assert_array_equal(pad(got.data), pad(want.data))
    if check_buses:
        assert [got.bus_names[i] for i in got.bus] == [want.bus_names[i] for i in want.bus]


class FormatRoundTrip:
    """Base of a format's round-trip tests; subclasses set the flags and write/read."""

    suffix = ".bin"
    check_fd = True
    check_remote_frames = True
    check_error_frames = True
    check_extended = True
    preserves_buses = True  # several buses in one file, with their names
    check_device_timestamps = False  # a second, hardware time per frame (bit-exact)
    timestamp_tolerance_ns = 0
    min_step_ns = 1  # smallest time step between frames the format keeps in order
    frames = 100_000

    def write(self, path, frames: RawFrames) -> None:
        raise NotImplementedError

    def read(self, path) -> RawFrames:
        raise NotImplementedError

    def _frames(self, n: int, seed: int = 0) -> RawFrames:
        buses = ("can0", "can1", "fd_bus") if self.preserves_buses else ("can0",)
        return random_frames(n, seed=seed, fd=self.check_fd, remote=self.check_remote_frames,
                             error=self.check_error_frames, extended=self.check_extended,
                             buses=buses, min_step_ns=self.min_step_ns,
                             device=self.check_device_timestamps)

    def test_round_trip_random_frames_bit_exact(self, tmp_path):
        frames = self._frames(self.frames)
        path = tmp_path / f"frames{self.suffix}"
        self.write(path, frames)
        assert_frames_equal(self.read(path), frames, self.timestamp_tolerance_ns,
                            self.preserves_buses, self.check_device_timestamps)

    def test_round_trip_one_frame(self, tmp_path):
        frames = self._frames(1, seed=3)
        path = tmp_path / f"one{self.suffix}"
        self.write(path, frames)
        assert_frames_equal(self.read(path), frames, self.timestamp_tolerance_ns,
                            self.preserves_buses, self.check_device_timestamps)

    def test_frame_kinds_present(self):
        frames = self._frames(2000, seed=1)
        kinds = {"fd": FLAG_FD, "remote": FLAG_REMOTE, "error": FLAG_ERROR,
                 "extended": FLAG_EXTENDED}
        wanted = {"fd": self.check_fd, "remote": self.check_remote_frames,
                  "error": self.check_error_frames, "extended": self.check_extended}
        for name, bit in kinds.items():
            assert bool(np.any(frames.flags & bit)) == wanted[name], name

    def test_missing_file_is_a_one_line_error(self, tmp_path):
        from rigval.base.errors import RigvalError

        with pytest.raises((RigvalError, FileNotFoundError)) as info:
            self.read(tmp_path / f"missing{self.suffix}")
        assert "\n" not in str(info.value)


class PythonCanIOContract:
    """python-can's contract for a writer/reader pair (its test/logformats_test.py): both
    take a path or an open binary file, keep it as `.file` and close it in `stop()` (the
    reader's again: harmless) and on leaving the context manager; the writer is a Listener,
    its `.file` can be flushed and fsynced while it writes; every message comes back equal
    (`Message.equals`, 1 us) in order."""

    writer_class: type
    reader_class: type
    suffix = ".bin"
    preserves_channel = True

    def _messages(self) -> list:
        from rigval.acquisition.can_messages import messages_from_frames

        return messages_from_frames(random_frames(300, seed=7, buses=("can0", "can1"),
                                                  min_step_ns=2_000))

    def _write_all(self, writer) -> None:
        import os

        for msg in self._messages():
            writer(msg)
        writer.file.flush()
        os.fsync(writer.file.fileno())

    def _check(self, got: list) -> None:
        want = self._messages()
        assert len(got) == len(want)
        for g, w in zip(got, want, strict=True):
            assert g.equals(w, timestamp_delta=1e-6, check_channel=self.preserves_channel), (g, w)

    def test_messages_hold_every_frame_kind(self):
        msgs = self._messages()
        assert any(m.is_fd and m.bitrate_switch for m in msgs)
        assert any(m.is_fd and m.error_state_indicator for m in msgs)
        assert any(m.is_remote_frame for m in msgs) and any(m.is_error_frame for m in msgs)
        assert any(m.is_extended_id for m in msgs) and not all(m.is_extended_id for m in msgs)

    def test_path_explicit_stop(self, tmp_path):
        path = tmp_path / f"p{self.suffix}"
        writer = self.writer_class(path)
        self._write_all(writer)
        writer.stop()
        assert writer.file.closed
        reader = self.reader_class(path)
        got = list(reader)
        reader.stop()
        assert reader.file.closed
        reader.stop()
        self._check(got)

    def test_path_context_manager(self, tmp_path):
        path = tmp_path / f"p{self.suffix}"
        with self.writer_class(str(path)) as writer:
            self._write_all(writer)
        assert writer.file.closed
        with self.reader_class(str(path)) as reader:
            got = list(reader)
        assert reader.file.closed
        self._check(got)

    def test_file_explicit_stop(self, tmp_path):
        path = tmp_path / f"f{self.suffix}"
        file = open(path, "wb")  # noqa: SIM115 - the writer closes it
        writer = self.writer_class(file)
        assert writer.file is file
        self._write_all(writer)
        writer.stop()
        assert file.closed
        file = open(path, "rb")  # noqa: SIM115 - the reader closes it
        reader = self.reader_class(file)
        assert reader.file is file
        got = list(reader)
        reader.stop()
        assert file.closed
        self._check(got)

    def test_file_context_manager(self, tmp_path):
        path = tmp_path / f"f{self.suffix}"
        with open(path, "wb") as file:
            with self.writer_class(file) as writer:
                self._write_all(writer)
            assert file.closed
        with open(path, "rb") as file:
            with self.reader_class(file) as reader:
                got = list(reader)
            assert file.closed
        self._check(got)
