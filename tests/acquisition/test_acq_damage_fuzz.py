"""Random damage (bytes overwritten, runs zeroed, the file cut) to a small recording: the
info, export and recover commands end with exit 0 or one line and exit 2, never another
exception, and whatever recover writes is a sound, complete recording."""

import contextlib
import io
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigval.acquisition.dbc import rig_dbc_path
from rigval.acquisition.recording_reader import read_raw, scan
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.cli.main import main
from tests.acquisition.conftest import write_in_blocks


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    """A folder holding `small.mcap`: 1.5 s of both rig buses in 0.25 s chunks (decoded
    layer on), closed, with bus statistics."""
    from rigval.acquisition.dbc import load_dbc
    from rigval.acquisition.synthetic_traffic import rig_frames

    folder = tmp_path_factory.mktemp("fuzz")
    frames = rig_frames(load_dbc(rig_dbc_path()), 1.5, bus_names=("powertrain", "dyno"))
    path = folder / "small.mcap"
    with RecordingWriter(path) as w:
        w.add_session_metadata({"cycle": "UDDS"})
        for bus in frames.bus_names:
            w.add_bus(bus, dbcs=[("rig.dbc", rig_dbc_path().read_text())])
        write_in_blocks(w, frames, 0.25)
        for bus in frames.bus_names:
            w.write_bus_stats(bus, {"frames": int(
                (frames.bus == frames.bus_names.index(bus)).sum())})
    return folder


@st.composite
def damage(draw) -> list[tuple]:
    """Edits at fractions of the file: bytes overwritten, a run zeroed, a cut."""
    edits: list[tuple] = [("byte", draw(st.floats(0, 1, exclude_max=True)),
                           draw(st.integers(0, 255))) for _ in range(draw(st.integers(0, 12)))]
    if draw(st.booleans()):  # a run zeroed, like a lost sector
        edits.append(("zero", draw(st.floats(0, 1, exclude_max=True)),
                      draw(st.integers(1, 4096))))
    if draw(st.booleans()):
        edits.append(("cut", draw(st.floats(0, 1)), 0))
    return edits


def _damaged(original: bytes, edits: list[tuple]) -> bytes:
    data = bytearray(original)
    for kind, where, value in edits:
        at = int(where * len(data))
        if kind == "byte" and at < len(data):
            data[at] = value
        elif kind == "zero":
            end = min(len(data), at + value)
            data[at:end] = bytes(end - at)
        elif kind == "cut":
            del data[at:]
    return bytes(data)


def _run(argv: list[str]) -> int:
    """main(argv): only exit 0, or exit 2 with one `rigval CMD: error:` line."""
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(argv)
    errors = [line for line in err.getvalue().splitlines() if ": error: " in line]
    assert (code, len(errors)) in ((0, 0), (2, 1)), (argv, code, err.getvalue())
    return code


def _commands_hold(work: Path, edits: list[tuple]) -> None:
    bad = work / "bad.mcap"
    bad.write_bytes(_damaged((work / "small.mcap").read_bytes(), edits))
    fixed = work / "fixed.mcap"
    fixed.unlink(missing_ok=True)
    _run(["info", str(bad)])
    _run(["export", str(bad), "-o", str(work / "out.log")])
    _run(["export", str(bad), "-o", str(work / "out.log"), "--skip-damaged"])
    if _run(["recover", str(bad), "-o", str(fixed)]) == 0:
        assert scan(fixed).complete
        read_raw(fixed)  # raises if the recovered file were not sound
        assert not scan(fixed, skip_damaged=True).damaged


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(edits=damage())
def test_random_damage_is_a_one_line_error_or_readable(work, edits):
    _commands_hold(work, edits)


@pytest.mark.fuzz
@settings(max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(edits=damage())
def test_random_damage_is_a_one_line_error_or_readable_many(work, edits):
    _commands_hold(work, edits)


def test_the_undamaged_recording_passes_cleanly(work):
    """The property's baseline: the small recording itself reads and recovers with exit 0."""
    assert _run(["info", str(work / "small.mcap")]) == 0
    assert _run(["recover", str(work / "small.mcap"), "-o", str(work / "clean.mcap")]) == 0
    assert len(read_raw(work / "clean.mcap")) == len(read_raw(work / "small.mcap"))
