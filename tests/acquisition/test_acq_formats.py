"""The shared round-trip suite applied to rigval's MCAP recording and its python-can plug-in
(paths, open files and pipes), and python-can's reader/writer contract for the plug-in."""

import contextlib
import gzip
import os
import shutil
import threading

import can
import numpy as np
import pytest

from rigval.acquisition import python_can_io
from rigval.acquisition.can_messages import messages_from_frames
from rigval.acquisition.interchange.messages import from_messages
from rigval.acquisition.mcap_records import MAGIC
from rigval.acquisition.python_can_io import McapCanReader, McapCanWriter
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_reader import read_raw
from rigval.acquisition.recording_writer import write_recording
from tests.acquisition.format_suite import (
    FormatRoundTrip,
    PythonCanIOContract,
    assert_frames_equal,
    random_frames,
)


class TestRigvalMcap(FormatRoundTrip):
    """RecordingWriter / read_raw on RawFrames: every field, ns timestamps, bus names,
    hardware timestamps."""

    suffix = ".mcap"
    check_device_timestamps = True

    def write(self, path, frames):
        write_recording(path, frames, block_frames=5000)

    def read(self, path):
        return read_raw(path)


class TestPythonCanPlugin(FormatRoundTrip):
    """McapCanWriter / McapCanReader on paths: what `python -m can.logger -f x.mcap` writes."""

    suffix = ".mcap"
    frames = 20_000
    timestamp_tolerance_ns = 1_000  # float seconds carry ~0.24 us at epoch 1.7e9 s
    min_step_ns = 2_000

    def write(self, path, frames):
        writer = McapCanWriter(path)  # a path, or a file object in the subclasses
        for msg in messages_from_frames(frames):
            writer.on_message_received(msg)
        writer.stop()

    def read(self, path):
        return from_messages(list(McapCanReader(path)))


class TestPythonCanPluginFileObjects(TestPythonCanPlugin):
    """The same on open binary files, which stop() closes."""

    def write(self, path, frames):
        with open(path, "wb") as file:
            super().write(file, frames)
            assert file.closed

    def read(self, path):
        with open(path, "rb") as file:
            reader = McapCanReader(file)
            frames = from_messages(list(reader))
            reader.stop()
            assert file.closed
        return frames


class TestPythonCanPluginPipes(TestPythonCanPlugin):
    """The same through pipes: the writer streams the MCAP into one, the reader (which needs
    random access) takes it from another."""

    def write(self, path, frames):
        with _piped(path, "wb") as file:
            super().write(file, frames)

    def read(self, path):
        with _piped(path, "rb") as file:
            assert not file.seekable()
            return from_messages(list(McapCanReader(file)))


@contextlib.contextmanager
def _piped(path, mode: str):
    """One end of a pipe, a thread serving the other: what is written to a "wb" end lands in
    `path`; an "rb" end gives the bytes of `path` (opened here: missing, an error)."""
    writing = mode == "wb"
    with open(path, "wb" if writing else "rb") as local:
        r, w = os.pipe()
        other = os.fdopen(r if writing else w, "rb" if writing else "wb")

        def serve():
            with other:
                shutil.copyfileobj(*((other, local) if writing else (local, other)))

        thread = threading.Thread(target=serve)
        thread.start()
        try:
            with os.fdopen(w if writing else r, mode) as file:
                yield file
        finally:
            thread.join()


class TestMcapPluginContract(PythonCanIOContract):
    writer_class = McapCanWriter
    reader_class = McapCanReader
    suffix = ".mcap"


class TestBLFContract(PythonCanIOContract):
    """python-can's own BLF pair meets the same contract (the reference for the one above)."""

    writer_class = can.BLFWriter
    reader_class = can.BLFReader
    suffix = ".blf"
    preserves_channel = False  # BLF keeps channel numbers


def test_gzip_through_python_can_logger_and_log_reader(tmp_path):
    """can.Logger("x.mcap.gz") hands the plug-in a gzip stream to write, can.LogReader one
    to read (no seeking from the end): every frame comes back."""
    frames = random_frames(3000, seed=8, buses=("can0", "can1"), min_step_ns=2_000)
    path = tmp_path / "run.mcap.gz"
    with can.Logger(str(path)) as logger:
        assert isinstance(logger, McapCanWriter)
        for msg in messages_from_frames(frames):
            logger(msg)
    with gzip.open(path, "rb") as f:
        assert f.read(8) == MAGIC
    with can.LogReader(str(path)) as reader:
        back = from_messages(list(reader))
    assert_frames_equal(back, frames, 1_000)


def test_writer_refuses_to_append(tmp_path):
    """python-can's logger passes `append`; an MCAP file cannot be appended to, so the plug-in
    refuses instead of overwriting the recording."""
    path = tmp_path / "keep.mcap"
    path.write_bytes(b"an earlier recording")
    with pytest.raises(ValueError, match="cannot append"):
        can.Logger(str(path), append=True)
    assert path.read_bytes() == b"an earlier recording"


def test_plugin_reader_passes_hardware_timestamps_through(tmp_path, monkeypatch):
    """The reader builds Messages a block at a time; each block keeps the frames' hardware
    timestamps (a Message carries one time, the recording's epoch time)."""
    frames = random_frames(2500, seed=9, buses=("can0", "can1"), device=True)
    path = tmp_path / "dev.mcap"
    write_recording(path, frames)
    blocks = []

    def spy(block):
        blocks.append(block)
        return messages_from_frames(block)

    monkeypatch.setattr(python_can_io, "messages_from_frames", spy)
    monkeypatch.setattr(python_can_io, "BLOCK_FRAMES", 1000)
    assert len(list(McapCanReader(path))) == len(frames)
    assert len(blocks) == 3
    seen = RawFrames.concat(blocks)
    np.testing.assert_array_equal(seen.device_timestamp_ns, frames.device_timestamp_ns)
    np.testing.assert_array_equal(seen.timestamp_ns, frames.timestamp_ns)


def test_python_can_finds_the_mcap_plugin_by_suffix(tmp_path):
    """Entry points `can.io.message_writer/reader` '.mcap' -> what can.logger/can.player use."""
    from importlib.metadata import entry_points

    writers = {e.name: e.value for e in entry_points(group="can.io.message_writer")}
    readers = {e.name: e.value for e in entry_points(group="can.io.message_reader")}
    assert writers[".mcap"] == "rigval.acquisition.python_can_io:McapCanWriter"
    assert readers[".mcap"] == "rigval.acquisition.python_can_io:McapCanReader"
    path = tmp_path / "run.mcap"
    with can.Logger(str(path)) as logger:
        assert isinstance(logger, McapCanWriter)
        logger.on_message_received(can.Message(timestamp=1.7e9, arbitration_id=0x101,
                                               data=b"\x01\x02", is_extended_id=False))
    back = list(can.LogReader(str(path)))
    assert len(back) == 1 and back[0].arbitration_id == 0x101 and back[0].data == b"\x01\x02"


def test_fd_dlc_follows_python_can(tmp_path):
    """python-can's `dlc` of an FD frame is its data length: the reader yields that (what e.g.
    udp_multicast checks), and the writer stores the DLC code again."""
    frames = random_frames(500, seed=10)
    path = tmp_path / "fd.mcap"
    write_recording(path, frames)
    msgs = list(McapCanReader(path))
    fd = [m for m in msgs if m.is_fd]
    assert fd and all(m.dlc == len(m.data) for m in fd) and max(m.dlc for m in fd) == 64
    copy = tmp_path / "copy.mcap"
    with McapCanWriter(copy) as writer:
        for msg in msgs:
            writer(msg)
    np.testing.assert_array_equal(read_raw(copy).dlc, frames.dlc)


def test_plugin_reader_on_a_foreign_file_object_is_a_one_line_error(tmp_path):
    from rigval.base.errors import RigvalError

    path = tmp_path / "junk.mcap"
    path.write_bytes(b"not a recording" * 10)
    with open(path, "rb") as file, pytest.raises(RigvalError) as info:
        list(McapCanReader(file))
    assert str(info.value) == f"{path}: not an MCAP file (bad magic)"
