"""Import/export: the shared format suite for BLF, ASC, log, CSV, TRC and MF4 (capability
flags from rigval.acquisition.interchange.formats), import into recordings, signal export, and
bad input."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rigval.acquisition.interchange import export_frames
from rigval.acquisition.interchange.export_frames import export_raw, write_frames
from rigval.acquisition.interchange.formats import FORMATS
from rigval.acquisition.interchange.import_frames import import_file, read_can_file
from rigval.acquisition.raw_frames import FLAG_ERROR, FLAG_FD, FLAG_REMOTE, RawFrames
from rigval.acquisition.recording_reader import read_attachments, read_bus_config, read_raw
from rigval.acquisition.recording_writer import write_recording
from rigval.analysis.decode import decode_recording
from rigval.analysis.export_signals import export_signals
from rigval.base.errors import RigvalError
from rigval.cli.main import main
from tests.acquisition.format_suite import FormatRoundTrip, assert_frames_equal, random_frames

RECORDINGS = Path(__file__).resolve().parents[2] / "recordings"

FIXTURE = Path(__file__).resolve().parents[2] / "recordings" / "nedc-economic.mcap"


class _CanFile(FormatRoundTrip):
    key = ""
    frames = 20_000
    preserves_buses = False  # channel numbers survive, names do not (see test below)
    min_step_ns = 2_000  # readers return float seconds

    def write(self, path, frames):
        write_frames(path, frames, self.key)

    def read(self, path):
        return read_can_file(path)


def _suite(key: str, **extra) -> type:
    f = FORMATS[key]
    attrs = dict(key=key, suffix=f.suffix, check_fd=f.fd, check_error_frames=f.error_frames,
                 check_remote_frames=f.remote_frames,
                 timestamp_tolerance_ns=f.timestamp_resolution_ns + f.start_resolution_ns + 1_000)
    attrs.update(extra)
    return type(f"Test{key.upper()}RoundTrip", (_CanFile,), attrs)


TestBLFRoundTrip = _suite("blf")
TestASCRoundTrip = _suite("asc")
TestLOGRoundTrip = _suite("log")
TestCSVRoundTrip = _suite("csv")
TestTRCRoundTrip = _suite("trc", check_extended=True)
TestMF4RoundTrip = _suite("mf4")


@pytest.mark.parametrize("key", [k for k, f in FORMATS.items() if f.channels])
def test_channels_keep_buses_apart(tmp_path, key):
    frames = random_frames(2000, seed=4, fd=FORMATS[key].fd, error=False, remote=False,
                           buses=("can0", "can1"), min_step_ns=2_000)
    path = tmp_path / f"two{FORMATS[key].suffix}"
    write_frames(path, frames, key)
    got = read_can_file(path)
    assert sorted(got.bus_names) == ["can0", "can1"]
    f = FORMATS[key]
    assert_frames_equal(got, frames, f.timestamp_resolution_ns + f.start_resolution_ns + 1_000)


@pytest.fixture(scope="module")
def fixture_slice(tmp_path_factory):
    """The first 20 s of the NEDC fixture as its own recording (rig.dbc attached)."""
    frames = read_raw(FIXTURE)
    part = frames.take(frames.timestamp_ns < frames.timestamp_ns[0] + 20_000_000_000)
    path = tmp_path_factory.mktemp("slice") / "slice.mcap"
    dbc = read_attachments(FIXTURE)["rig.dbc"].decode()
    write_recording(path, part, dbcs={"rig": [("rig.dbc", dbc)]}, decode=False)
    return path, part


@pytest.mark.parametrize("key", ["blf", "mf4", "log"])
def test_export_then_import_gives_the_same_recording(tmp_path, fixture_slice, key):
    path, original = fixture_slice
    exported, _ = export_raw(path, tmp_path / f"x.{key}")
    out = import_file(exported, tmp_path / "back.mcap", bus="rig").path
    back = read_raw(out)
    if FORMATS[key].error_frames:
        assert_frames_equal(back, original, 1_000)
    else:  # the format keeps error frames, not their id/data
        data = ~original.is_error
        assert int(back.is_error.sum()) == int(original.is_error.sum())
        np.testing.assert_array_equal(back.data[~back.is_error], original.data[data])
    assert "rig.dbc" in read_attachments(out)
    assert read_bus_config(out)["rig"]["decoded"] == "true"
    want = decode_recording(path)["MCU_Status"]
    got = decode_recording(out)["MCU_Status"]
    np.testing.assert_array_equal(got["MotorTorque"], want["MotorTorque"])


def test_asc_start_with_few_milliseconds(tmp_path):
    """python-can's ASCWriter writes "00.2" for 2 ms (read back as 200 ms): worked around."""
    frames = random_frames(100, seed=5, fd=False, error=False, remote=False)
    frames.timestamp_ns += 1_765_000_001_002_000_000 - int(frames.timestamp_ns[0])
    path = tmp_path / "ms.asc"
    write_frames(path, frames, "asc")
    got = read_can_file(path)
    assert np.abs(got.timestamp_ns - frames.timestamp_ns).max() < 1_000_000


def test_import_relative_timestamps_use_start_time(tmp_path):
    """A candump log with times from 0 s is put on --start-time (default: file time)."""
    import os
    from datetime import UTC, datetime

    log = tmp_path / "rel.log"
    log.write_text("(0.000000) can0 101#0011223344556677\n(0.010000) can0 102#01\n")
    start = datetime(2026, 3, 1, 12, 0, tzinfo=UTC)
    got = read_can_file(log, start_time=start)
    start_ns = int(start.timestamp()) * 1_000_000_000
    np.testing.assert_array_equal(got.timestamp_ns, [start_ns, start_ns + 10_000_000])
    os.utime(log, (1_767_261_600, 1_767_261_600))
    got = read_can_file(log)
    assert int(got.timestamp_ns[-1]) == 1_767_261_600 * 1_000_000_000


def test_signals_long_and_wide(tmp_path, fixture_slice):
    path, _ = fixture_slice
    out, done = export_signals(path, tmp_path / "s.parquet")
    long = pd.read_parquet(out)
    assert list(long.columns) == ["timestamp_ns", "time_s", "signal", "value"]
    assert "MCU_Power.DcVoltage" in set(long["signal"])
    assert done.rows == len(long) and done.signals == long["signal"].nunique()
    out, done = export_signals(path, tmp_path / "w.csv", raster_s=0.1, names="canonical")
    wide = pd.read_csv(out)
    assert {"time_s", "dc_voltage_v", "gear", "MCU_Status.MCU_Counter"} <= set(wide.columns)
    assert (done.rows, done.signals) == (len(wide), wide.shape[1] - 1)
    np.testing.assert_allclose(np.diff(wide["time_s"]), 0.1)
    v = long[long["signal"] == "MCU_Power.DcVoltage"]
    t = wide["time_s"].to_numpy()[5:50]
    np.testing.assert_allclose(wide["dc_voltage_v"].to_numpy()[5:50],
                               np.interp(t, v["time_s"], v["value"]), atol=1e-9)
    gear = long[long["signal"] == "TCU_Status.Gear"]
    held = gear["value"].to_numpy()[np.searchsorted(gear["time_s"], t + 1e-4, "right") - 1]
    np.testing.assert_array_equal(wide["gear"].to_numpy()[5:50], held)


@pytest.mark.parametrize("group_frames", [997, 10**9])
def test_signals_export_in_slices_equals_decoding_at_once(tmp_path, monkeypatch, group_frames):
    """The session (4 segments, 2 buses) exported a slice at a time gives what decoding it
    whole gives: every sample, in (timestamp, signal) order; the raster of each whole signal."""
    from rigval.acquisition.session_files import open_session
    from rigval.analysis import align
    from rigval.analysis import export_signals as es

    monkeypatch.setattr(es, "SLICE_FRAMES", group_frames)
    session = RECORDINGS / "ece3-pt-dyno"
    out, _ = export_signals(session, tmp_path / "s.parquet")
    got = pd.read_parquet(out)
    decoded = decode_recording(open_session(session))
    parts = [pd.DataFrame({"timestamp_ns": df["timestamp_ns"], "time_s": df["time_s"],
                           "signal": f"{key.replace('/', '.')}.{sig}",
                           "value": df[sig].to_numpy(dtype=float, na_value=np.nan)})
             for key, df in decoded.items() for sig in df.columns[2:]]
    want = pd.concat(parts, ignore_index=True).dropna(subset=["value"])
    want = want.sort_values(["timestamp_ns", "signal"], kind="stable", ignore_index=True)
    pd.testing.assert_frame_equal(got.astype({"signal": str}), want, check_dtype=False)

    out, _ = export_signals(session, tmp_path / "w.parquet", raster_s=0.5)
    wide = pd.read_parquet(out)
    grid = wide["time_s"].to_numpy()
    np.testing.assert_array_equal(grid, np.arange(grid.size) * 0.5)
    for name in ("pt.MCU_Power.DcVoltage", "dyno.DYNO_Shaft.HalfshaftTorque"):
        w = want[want["signal"] == name]
        np.testing.assert_array_equal(
            wide[name].to_numpy(),
            align.resample_signal(w["time_s"].to_numpy(), w["value"].to_numpy(), grid, "float"))


@pytest.mark.parametrize("raster_s", [None, 0.5])
def test_signals_export_of_blocks_out_of_time_order(tmp_path, fixture_slice, monkeypatch,
                                                    raster_s):
    """Blocks written out of time order (odd blocks first): the export, in slices of 997
    frames, is the export of the same frames written in order, long rows still sorted."""
    from rigval.acquisition.recording_writer import RecordingWriter
    from rigval.analysis import export_signals as es

    monkeypatch.setattr(es, "SLICE_FRAMES", 997)
    path, frames = fixture_slice
    dbc = read_attachments(path)["rig.dbc"].decode()
    shuffled = tmp_path / "shuffled.mcap"
    with RecordingWriter(shuffled) as w:
        w.add_bus("rig", dbcs=[("rig.dbc", dbc)], decode=False)
        blocks = [slice(lo, lo + 500) for lo in range(0, len(frames), 500)]
        for block in blocks[1::2] + blocks[0::2]:
            w.write_bus_frames("rig", frames.take(block))
    suffix = ".parquet"
    want = pd.read_parquet(export_signals(path, tmp_path / f"a{suffix}", raster_s)[0])
    got = pd.read_parquet(export_signals(shuffled, tmp_path / f"b{suffix}", raster_s)[0])
    pd.testing.assert_frame_equal(got, want)


def test_foreign_file_is_a_one_line_error(tmp_path):
    bad = tmp_path / "junk.blf"
    bad.write_bytes(b"this is not a BLF file" * 10)
    with pytest.raises(RigvalError) as info:
        import_file(bad, tmp_path / "out.mcap")
    assert "\n" not in str(info.value) and "junk.blf" in str(info.value)
    assert not (tmp_path / "out.mcap").exists()


def test_dbc_that_matches_nothing_is_a_warning_and_raw_only(tmp_path):
    frames = random_frames(200, seed=9, fd=False, error=False, remote=False, extended=False)
    frames.arbitration_id[:] = 0x7F0  # no rig.dbc message has this id
    log = tmp_path / "other.log"
    write_frames(log, frames, "log")
    result = import_file(log, tmp_path / "out.mcap")
    assert result.warnings == ["rig.dbc matches none of the frame IDs of other.log: not "
                               "attached", "other.log imported raw only (no DBC matches it)"]
    assert len(read_raw(result.path)) == 200
    assert read_attachments(result.path) == {}
    assert read_bus_config(result.path)["can0"]["decoded"] == "false"


ASC_HEAD = ("date Tue Dec 15 15:56:21.239 2026\nbase hex  timestamps absolute\n"
            "Begin Triggerblock Tue Dec 15 15:56:21.239 2026\n 0.000000 1  101  Rx   d 1 11\n")
LOG_HEAD = "(1765000000.1) can0 101#11\n"


@pytest.mark.parametrize("name, text, message", [
    ("t.log", LOG_HEAD + "(-1765000000.5) can0 102#8C\n", "timestamp -1765000000.5 is not "
     "a time between 1970 and 2106"),
    ("t.log", LOG_HEAD + "(nan) can0 102#8C\n", "timestamp nan is not a time between 1970 "
     "and 2106"),
    ("t.log", LOG_HEAD + "(1e300) can0 102#8C\n", "timestamp 1e+300 is not a time between "
     "1970 and 2106"),
    ("t.asc", ASC_HEAD + " 0.001000 CANFD   1 Rx        -101    1 0 8  8 9F 93 53 0D EE A9 "
     "BB 15        0    0     3000        0        0        0        0        0\n"
     "End TriggerBlock\n", "ID -257 does not fit 29 bits"),  # ASC IDs are hex
])
def test_frame_no_bus_carries_is_a_one_line_error(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(RigvalError) as info:
        import_file(path, tmp_path / "out.mcap")
    assert str(info.value) == f"{path}: frame 2: {message}"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


@pytest.mark.parametrize("argv, message", [
    (["import", "x.xyz", "-o", "o.mcap"], "unknown CAN file format"),
    (["import", "missing.blf", "-o", "o.mcap"], "file not found"),
    (["export", "missing.mcap", "--to", "blf", "-o", "o.blf"], "not found"),
    (["export", "FIXTURE", "-o", "o.txt", "--signals"], ".parquet or .csv"),
    (["export", "FIXTURE", "-o", "o.blf", "--to", "blf", "--bus", "nope"], "no bus"),
])
def test_cli_bad_input_one_line_exit_2(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    argv = [str(FIXTURE) if a == "FIXTURE" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not [p for p in tmp_path.iterdir()]


def test_cli_export_and_import(tmp_path, fixture_slice, capsys):
    path, original = fixture_slice
    assert main(["export", str(path), "--to", "blf", "-o", str(tmp_path / "a.blf")]) == 0
    assert main(["import", str(tmp_path / "a.blf"), "--bus", "rig",
                 "-o", str(tmp_path / "a.mcap")]) == 0
    assert len(read_raw(tmp_path / "a.mcap")) == len(original)
    assert main(["export", str(tmp_path / "a.mcap"), "--signals", "--raster", "0.5",
                 "-o", str(tmp_path / "a.parquet")]) == 0
    assert "signals ->" in capsys.readouterr().err


def test_mf4_decodes_with_asammdf_bus_logging(tmp_path, fixture_slice):
    """The MF4 export is ASAM bus logging: asammdf's extract_bus_logging decodes it with
    rig.dbc to the same values as rigval's decoder."""
    from asammdf import MDF

    from rigval.acquisition.dbc import rig_dbc_path

    path, _ = fixture_slice
    mf4, _ = export_raw(path, tmp_path / "x.mf4")
    mdf = MDF(str(mf4))
    try:
        decoded = mdf.extract_bus_logging({"CAN": [(str(rig_dbc_path()), 0)]})
        torque = decoded.get("MotorTorque").samples
        volts = decoded.get("DcVoltage").samples
    finally:
        mdf.close()
    want = decode_recording(path)
    np.testing.assert_allclose(torque, want["MCU_Status"]["MotorTorque"], atol=1e-9)
    np.testing.assert_allclose(volts, want["MCU_Power"]["DcVoltage"], atol=1e-9)


@pytest.fixture(scope="module")
def device_recording(tmp_path_factory):
    """A recording whose frames carry hardware timestamps (a tenth without: -1)."""
    frames = random_frames(5000, seed=21, buses=("can0", "can1"), device=True,
                           min_step_ns=2_000)
    path = tmp_path_factory.mktemp("dev") / "dev.mcap"
    write_recording(path, frames, decode=False)
    return path, read_raw(path)


@pytest.mark.parametrize("key", list(FORMATS))
def test_export_passes_hardware_timestamps_through_and_names_their_loss(
        tmp_path, monkeypatch, device_recording, key):
    """No export format holds a second time per frame: every block handed to the format's
    writer still carries the frames' hardware timestamps, and the note names their loss."""
    path, frames = device_recording
    assert frames.device_timestamp_ns is not None
    blocks = []

    def tapped(parts):
        for part in parts:
            blocks.append(part)
            yield part

    def spy(convert):  # collects the RawFrames handed to it, or passed through its iterable
        def wrapped(*args):
            args = [a if isinstance(a, RawFrames | str | Path) else tapped(a) for a in args]
            blocks.extend(a for a in args if isinstance(a, RawFrames))
            return convert(*args)
        return wrapped

    monkeypatch.setattr(export_frames, "to_messages", spy(export_frames.to_messages))
    monkeypatch.setattr(export_frames, "write_mf4", spy(export_frames.write_mf4))
    monkeypatch.setattr(export_frames, "BLOCK", 1500)
    _, lost = export_raw(path, tmp_path / f"x{FORMATS[key].suffix}", key)
    want = frames
    if key == "trc":  # left out: FD, error and remote frames
        want = frames.take((frames.flags & (FLAG_FD | FLAG_ERROR | FLAG_REMOTE)) == 0)
    assert len(blocks) == (1 if key == "mf4" else -(-len(want) // 1500))
    seen = RawFrames.concat(blocks)
    assert_frames_equal(seen, want, check_device_timestamps=True)
    n_dev = int(np.count_nonzero(frames.device_timestamp_ns >= 0))
    assert f"{n_dev} frames lose their device (interface) timestamp" in lost


def test_mf4_written_in_parts_equals_mf4_written_at_once(tmp_path, monkeypatch):
    """MF4 extended batch by batch (the first batch without error or remote frames) holds
    the same groups, samples and times as one append of everything."""
    from asammdf import MDF

    from rigval.acquisition.interchange import mf4_frames

    plain = random_frames(700, seed=41, error=False, remote=False, buses=("a", "b"),
                          min_step_ns=2_000)
    rest = random_frames(9000, seed=42, buses=("a", "b"), min_step_ns=2_000)
    rest.timestamp_ns += int(plain.timestamp_ns[-1] - rest.timestamp_ns[0]) + 5_000
    frames = RawFrames.concat([plain, rest])
    write_frames(tmp_path / "once.mf4", frames, "mf4")
    monkeypatch.setattr(mf4_frames, "BATCH_FRAMES", 1000)
    parts = [plain] + [rest.take(slice(lo, lo + 650)) for lo in range(0, len(rest), 650)]
    write_frames(tmp_path / "parts.mf4", iter(parts), "mf4")
    once, in_parts = MDF(str(tmp_path / "once.mf4")), MDF(str(tmp_path / "parts.mf4"))
    try:
        assert once.header.start_time == in_parts.header.start_time
        for group in ("CAN_DataFrame", "CAN_ErrorFrame", "CAN_RemoteFrame"):
            a, b = once.get(group), in_parts.get(group)
            assert len(a.samples) == int(np.count_nonzero(
                {"CAN_DataFrame": ~frames.is_error & ((frames.flags & FLAG_REMOTE) == 0),
                 "CAN_ErrorFrame": frames.is_error,
                 "CAN_RemoteFrame": (frames.flags & FLAG_REMOTE) != 0}[group]))
            np.testing.assert_array_equal(b.timestamps, a.timestamps)
            assert b.samples.dtype == a.samples.dtype
            np.testing.assert_array_equal(b.samples, a.samples)
    finally:
        once.close()
        in_parts.close()
    back = read_can_file(tmp_path / "parts.mf4")
    assert_frames_equal(back, read_can_file(tmp_path / "once.mf4"))
    assert_frames_equal(back, frames, 1_000, check_buses=False)


SESSION = FIXTURE.parent / "ece3-pt-dyno"  # a rotated session: several segments, two buses


@pytest.mark.parametrize("key", ["blf", "mf4"])
def test_export_of_a_rotated_session_streams_in_time_order(tmp_path, monkeypatch, key):
    """A session of several segments and two buses exports in timestamp order, every frame
    once, handed to the writer in parts of about a block, not a segment."""
    from rigval.acquisition.session_files import open_session

    session = open_session([SESSION])
    want = RawFrames.concat([read_raw(p) for p in session.paths])
    want = want.take(np.argsort(want.timestamp_ns, kind="stable"))
    segment = min(len(read_raw(p)) for p in session.paths)
    parts = []
    original = export_frames.write_frames

    def spy(path, frames, fmt):
        def tapped():
            for part in frames:
                parts.append(len(part))
                yield part
        return original(path, tapped(), fmt)

    monkeypatch.setattr(export_frames, "write_frames", spy)
    out, _ = export_raw([SESSION], tmp_path / f"s.{key}")
    back = read_can_file(out)
    assert bool(np.all(np.diff(back.timestamp_ns) >= 0))
    np.testing.assert_array_equal(back.bus, want.bus)
    assert_frames_equal(back, want, 1_000, check_buses=False)
    assert sum(parts) == len(want) and max(parts) < segment // 10


def test_losses_counted_in_parts_name_what_the_format_cannot_keep():
    """The tally of a session's parts counts as the whole would: FD, error and remote
    frames, device timestamps and buses, in the notes of a format that cannot hold them."""
    from rigval.acquisition.interchange.formats import FrameTally, losses

    frames = random_frames(3000, seed=43, buses=("pt", "dyno"), device=True)
    tally = FrameTally()
    for lo in range(0, len(frames), 400):
        tally.add(frames.take(slice(lo, lo + 400)))
    n_fd = int(frames.is_fd.sum())
    n_err = int(frames.is_error.sum())
    n_rtr = int(np.count_nonzero(frames.flags & FLAG_REMOTE))
    n_dev = int(np.count_nonzero(frames.device_timestamp_ns >= 0))
    assert losses(tally, "csv") == [
        f"{n_fd} CAN FD frames lose their FD flags",
        f"{n_dev} frames lose their device (interface) timestamp",
        "2 buses are merged into one"]
    assert losses(tally, "trc") == [
        f"{n_fd} CAN FD frames lose their FD flags and are left out",
        f"{n_err} error frames lose their id and data and are left out",
        f"{n_rtr} remote frames are left out",
        f"{n_dev} frames lose their device (interface) timestamp",
        "timestamps are rounded to 1 us"]


def test_cli_export_of_a_session_with_a_missing_segment(tmp_path, capsys):
    """A missing segment: one line naming it, exit 2, nothing written; --allow-gaps exports
    the rest and notes the gap."""
    import shutil

    files = sorted(SESSION.glob("*.mcap"))
    kept = files[:1] + files[2:]
    for f in kept:
        shutil.copy(f, tmp_path / f.name)
    out = tmp_path / "out" / "s.blf"
    out.parent.mkdir()
    argv = ["export", str(tmp_path), "--to", "blf", "-o", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert files[1].name in err and "\n" not in err and not out.exists()
    assert main([*argv, "--allow-gaps"]) == 0
    assert f"note: segment file {files[1].name} is missing" in capsys.readouterr().err
    assert len(read_can_file(out)) == sum(len(read_raw(f)) for f in kept)
