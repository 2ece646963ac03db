"""A recording whose write fails before its first whole chunk leaves no file (nothing in it
could be recovered), and the one-line error says so."""

import os
import stat
import sys
from pathlib import Path

import pytest

from rigval.acquisition.recording_writer import RecordingWriter
from rigval.base.errors import RigvalError
from tests.namespaces import run_on_small_disk


@pytest.mark.slow
def test_rig_out_on_a_disk_too_small_for_one_chunk_leaves_no_file(tmp_path):
    disk, kept = tmp_path / "disk", tmp_path / "kept"
    rigval = Path(sys.executable).with_name("rigval")
    out = disk / "nedc.mcap"
    result = run_on_small_disk(f"{rigval} rig --out {out}", disk, "64k", kept)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [
        f"rigval rig: error: write to {out} failed: No space left on device; "
        "nothing was recorded, no file is left"]
    assert list(kept.iterdir()) == []


class _FullAfter:
    """A binary file that takes `room` bytes, then fails as a full disk does."""

    def __init__(self, path: Path, room: int):
        self._file, self._room = open(path, "wb"), room  # noqa: SIM115 - closed in close()
        self.name = str(path)

    def write(self, data: bytes) -> int:
        if self._file.tell() + len(data) > self._room:
            raise OSError(28, "No space left on device")
        return self._file.write(data)

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def test_a_stream_the_caller_opened_is_left_to_the_caller(tmp_path):
    target = tmp_path / "x.mcap"
    stream = _FullAfter(target, 16)
    with pytest.raises(RigvalError, match=r"failed: No space left on device$"):
        RecordingWriter(stream)
    assert target.exists()  # the caller's file: not removed


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
def test_a_device_that_refuses_the_write_is_never_removed():
    refused = r"^write to /dev/full failed: No space left on device$"
    with pytest.raises(RigvalError, match=refused), RecordingWriter("/dev/full") as writer:
        writer.add_bus("can0")
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)
