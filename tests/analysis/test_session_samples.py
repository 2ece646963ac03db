"""The one session-reading path: a session read in time order whatever order its blocks are
stored in (a shuffled copy: `tests.shuffled_recording`), and analyze, `export --signals` and
the analysis raster giving the same canonical samples and figures from it."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rigval.acquisition import time_order
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.session_files import open_session
from rigval.acquisition.session_samples import CanonicalSamples
from rigval.acquisition.signal_decoder import signal_kind
from rigval.analysis.export_signals import export_signals
from rigval.analysis.rig_signals import open_rig_session, read_rig_signals
from rigval.base.signals import resample_kind
from tests.shuffled_recording import shuffle_blocks

RECORDINGS = Path(__file__).resolve().parents[2] / "recordings"
SESSION = RECORDINGS / "ece3-pt-dyno"
BLOCKS_PER_CHUNK = 25  # a few chunks per segment, each written in a shuffled order


@pytest.fixture(scope="module")
def shuffled(tmp_path_factory) -> Path:
    """The 4-segment fixture, every segment's blocks rewritten out of time order."""
    folder = tmp_path_factory.mktemp("shuffled")
    for k, path in enumerate(sorted(SESSION.glob("*.mcap"))):
        shuffle_blocks(path, folder / path.name, seed=k, blocks_per_chunk=BLOCKS_PER_CHUNK)
    return folder


def _held_sizes(monkeypatch) -> list[int]:
    """The frames the time-order merge holds after each chunk read."""
    sizes: list[int] = []
    original = time_order._merged

    def spy(held, part):
        both = original(held, part)
        sizes.append(len(both))
        return both

    monkeypatch.setattr(time_order, "_merged", spy)
    return sizes


def test_a_shuffled_session_reads_in_time_order_holding_about_a_chunk(shuffled, monkeypatch):
    session = open_session([shuffled])
    starts = [ref.start_ns for ref in session.segments[0].index.chunks]
    assert starts != sorted(starts)  # the chunks are out of time order in the file
    want = RawFrames.concat(list(open_session([SESSION]).iter_frames()))
    held = _held_sizes(monkeypatch)
    parts = list(session.iter_frames())
    got = RawFrames.concat(parts)
    assert bool(np.all(np.diff(got.timestamp_ns) >= 0))
    np.testing.assert_array_equal(got.timestamp_ns, want.timestamp_ns)
    np.testing.assert_array_equal(got.arbitration_id, want.arbitration_id)
    np.testing.assert_array_equal(got.data, want.data)
    chunks = sum(len(s.index.chunks) for s in session.segments)
    per_chunk = len(got) / chunks
    assert len(parts) > chunks and max(held) < 3 * per_chunk  # not the session: ~48 chunks


def test_a_block_with_a_frame_before_its_time_is_one_line(tmp_path):
    """The one thing time order relies on: a block's frames in reception order."""
    from rigval.acquisition.recording_writer import RecordingWriter
    from rigval.base.errors import RigvalError
    from tests.acquisition.test_import_export import random_frames

    frames = random_frames(400, seed=3)
    ts = frames.timestamp_ns.copy()
    ts[250:] -= ts[250] - ts[10]  # the second block starts inside the first one's frames
    backwards = RawFrames.from_matrix(ts, frames.arbitration_id, frames.flags, frames.dlc, frames.length,
                          frames.data, frames.bus, frames.bus_names)
    path = tmp_path / "back.mcap"
    with RecordingWriter(path) as w:
        w.add_bus(frames.bus_names[0], decode=False)
        w.write_bus_frames(frames.bus_names[0], backwards.take(slice(0, 200)))
        w.close_chunk()
        w.write_bus_frames(frames.bus_names[0], backwards.take(slice(200, 400)))
    with pytest.raises(RigvalError, match="before its block's time") as err:
        list(open_session(path).iter_frames())
    assert "\n" not in str(err.value)


def _analysis_samples(path) -> tuple[dict, dict]:
    """The canonical samples analyze rasters (name -> (timestamp_ns, values)) and each
    signal's bus."""
    rig = open_rig_session(path, [])
    samples = CanonicalSamples(rig.files, rig.dbcs, rig.resolved)
    parts: dict = {}
    for pieces in samples:
        for name, ts, y in pieces:
            parts.setdefault(name, []).append((ts, y))
    return ({name: (np.concatenate([t for t, _ in p]), np.concatenate([y for _, y in p]))
             for name, p in parts.items()}, {n: s.bus for n, s in samples.chosen.items()})


def _export_samples(path, out: Path) -> pd.DataFrame:
    export_signals(path, out, names="canonical")
    return pd.read_parquet(out)


@pytest.mark.parametrize("which", ["ordered", "shuffled"])
def test_analyze_and_export_yield_equal_canonical_samples(shuffled, tmp_path, which):
    path = [SESSION] if which == "ordered" else [shuffled]
    samples, bus_of = _analysis_samples(path)
    rows = _export_samples(path, tmp_path / "signals.parquet")
    assert {"vehicle_speed_kmh", "halfshaft_torque_nm"} <= samples.keys()
    assert bus_of["halfshaft_torque_nm"] == "dyno" and bus_of["vehicle_speed_kmh"] == "pt"
    for name, (ts, y) in samples.items():
        mine = rows[rows["signal"] == f"{bus_of[name]}.{name}"]
        np.testing.assert_array_equal(mine["timestamp_ns"].to_numpy(), ts, err_msg=name)
        np.testing.assert_array_equal(mine["value"].to_numpy(), y, err_msg=name)
    if which == "shuffled":  # and both equal the ordered session's
        ordered, _ = _analysis_samples([SESSION])
        assert ordered.keys() == samples.keys()
        for name, (ts, y) in ordered.items():
            np.testing.assert_array_equal(samples[name][0], ts)
            np.testing.assert_array_equal(samples[name][1], y)


@pytest.mark.slow
def test_a_shuffled_session_analyses_to_the_same_report(shuffled):
    from rigval.analysis.pipeline import analyze_recording, json_safe

    def figures(path):
        report = analyze_recording(path).report
        return json.dumps(json_safe({k: v for k, v in report.items() if k != "recording"}),
                          sort_keys=True)

    assert figures([shuffled]) == figures([SESSION])


def test_export_rasters_a_canonical_signal_by_the_analysis_rule(tmp_path):
    """Motor temperature is an integer-scaled DBC signal (DBC kind: int, held) but a float
    canonical signal (interpolated): the canonical export's raster equals the analysis'."""
    path = RECORDINGS / "udds-economic.mcap"
    session = open_session(path)
    sig = session.bus_dbcs()["rig"].get_message_by_name("MCU_Temps").get_signal_by_name(
        "MotorTemp")
    assert signal_kind(sig) == "int" and resample_kind("motor_temp_c") == "float"
    raster, _, _ = read_rig_signals(path, [])
    out = tmp_path / "wide.parquet"
    export_signals(path, out, raster_s=0.1, names="canonical")
    wide = pd.read_parquet(out)
    n = min(len(wide), raster.time_s.size)
    np.testing.assert_allclose(wide["time_s"].to_numpy()[:n], raster.time_s[:n], atol=1e-9)
    got, want = wide["motor_temp_c"].to_numpy()[:n], raster.columns["motor_temp_c"][:n]
    np.testing.assert_array_equal(got, want)
    assert not np.array_equal(want, np.round(want))  # interpolated between the 1 degC steps


@pytest.mark.parametrize("which", ["ordered", "shuffled"])
def test_the_rerun_view_shows_the_signals_the_analysis_takes(shuffled, tmp_path, which):
    """`rigval view FILE.mcap` reads as the analysis does: the dyno bus's signals too, which
    the pt bus's DBC maps but pt does not carry."""
    from rigval.analysis.reports.recording_rrd import write_recording_rrd

    path = SESSION if which == "ordered" else shuffled
    samples, _ = _analysis_samples([path])
    _, names = write_recording_rrd(path, tmp_path / "view.rrd")
    assert set(names) == samples.keys() and "halfshaft_torque_nm" in names


def test_a_slice_joins_small_parts_and_passes_a_large_one_uncopied():
    """iter_slices joins what the chunks let go until a slice is full, but a part of a
    quarter slice or more comes as it is (not copied into a join); either way the
    frames are the session's, in time order, each once."""
    from rigval.acquisition.session_samples import iter_slices

    session = open_session(RECORDINGS / "udds-economic.mcap")
    parts = list(session.iter_frames(block_parts=False))
    whole = RawFrames.concat(parts)
    for slice_frames in (4 * max(len(p) for p in parts), 10 * sum(len(p) for p in parts)):
        slices = list(iter_slices(open_session(RECORDINGS / "udds-economic.mcap"),
                                  slice_frames))
        joined = RawFrames.concat(slices)
        assert np.array_equal(joined.timestamp_ns, whole.timestamp_ns)
        assert np.array_equal(joined.data, whole.data)
    assert len(slices) == 1  # a slice larger than the session: every part joined
    big = list(iter_slices(open_session(RECORDINGS / "udds-economic.mcap"), 4))
    assert [len(s) for s in big] == [len(p) for p in parts]  # each part alone, as it came


def _frames(ts: list[int], ident: int) -> RawFrames:
    n = len(ts)
    return RawFrames.from_matrix(np.array(ts, np.int64), np.full(n, ident, np.uint32), np.zeros(n, np.uint8),
                     np.full(n, 8, np.uint8), np.full(n, 8, np.uint8), np.zeros((n, 8), np.uint8),
                     np.zeros(n, np.uint16), ["can0"])


def test_frames_at_the_next_chunks_start_go_out_before_it_is_read(monkeypatch):
    """A chunk's last frames at exactly the next chunk's start are released with the rest
    of it (a later frame at that time follows them: ties in reading order), so the next
    chunk is not merged with them; the order is the stable merge's either way."""
    merges = []
    original = time_order._merged
    monkeypatch.setattr(time_order, "_merged", lambda h, p: merges.append(len(h)) or
                        original(h, p))
    a, b, c = _frames([10, 20, 30, 30], 1), _frames([30, 30, 40], 2), _frames([30, 50], 3)
    chunks = [(a, np.array([10])), (b, np.array([30])), (c, np.array([30]))]
    parts = list(time_order.merge_chunks(chunks, [10, 30, 30], block_parts=False))
    assert [len(p) for p in parts] == [4, 2, 3]  # a whole; b to 30; b's 40 merged with c
    joined = RawFrames.concat(parts)
    assert joined.timestamp_ns.tolist() == [10, 20, 30, 30, 30, 30, 30, 40, 50]
    assert joined.arbitration_id.tolist() == [1, 1, 1, 1, 2, 2, 3, 2, 3]
    assert merges == [1]  # only b's frame after c's start waited for c
