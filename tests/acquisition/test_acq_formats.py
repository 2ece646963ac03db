"""The shared round-trip suite applied to rigval's MCAP recording and its python-can plug-in."""

import can
import numpy as np

from rigval.acquisition.can_messages import frames_from_messages, messages_from_frames
from rigval.acquisition.python_can_io import McapCanReader, McapCanWriter
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_reader import read_raw
from rigval.acquisition.recording_writer import write_recording
from tests.acquisition.format_suite import FormatRoundTrip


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
    """McapCanWriter / McapCanReader: what `python -m can.logger -f x.mcap` writes."""

    suffix = ".mcap"
    frames = 20_000
    timestamp_tolerance_ns = 1_000  # float seconds carry ~0.24 us at epoch 1.7e9 s
    min_step_ns = 2_000

    def write(self, path, frames):
        writer = McapCanWriter(str(path))
        for msg in messages_from_frames(frames):
            writer.on_message_received(msg)
        writer.stop()

    def read(self, path):
        msgs = list(McapCanReader(str(path)))
        return _frames_of(msgs)


def _frames_of(msgs: list[can.Message]) -> RawFrames:
    names = list(dict.fromkeys(m.channel for m in msgs))
    parts = [frames_from_messages([m for m in msgs if m.channel == n], n) for n in names]
    if not parts:
        return frames_from_messages([], "can0")
    width = max(p.data.shape[1] for p in parts)
    cat = lambda k: np.concatenate([getattr(p, k) for p in parts])  # noqa: E731
    data = np.concatenate([np.pad(p.data, ((0, 0), (0, width - p.data.shape[1])))
                           for p in parts])
    bus = np.concatenate([np.full(len(p), i, np.uint16) for i, p in enumerate(parts)])
    ts = cat("timestamp_ns")
    order = np.argsort(ts, kind="stable")
    return RawFrames(ts[order], cat("arbitration_id")[order], cat("flags")[order],
                     cat("dlc")[order], cat("length")[order], data[order], bus[order], names)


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
