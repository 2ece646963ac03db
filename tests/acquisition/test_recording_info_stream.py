"""`rigval info` from the writer's stored figures and read block by block: reception gaps
against hand-made intervals (the median found among the long intervals too), per-ID counts,
blocks out of time order, and the stored figures equal to reading the frames."""

from pathlib import Path

import numpy as np
import pytest

from rigval.acquisition import bus_tally, recording_info
from rigval.acquisition.raw_frames import FLAG_ERROR, FLAG_EXTENDED, RawFrames
from rigval.acquisition.recording_info import summarize
from rigval.acquisition.recording_reader import scan
from rigval.acquisition.recording_writer import RecordingWriter, write_recording

START_NS = 1_700_000_000_000_000_000
MS = 1_000_000
RECORDINGS = Path(__file__).resolve().parents[2] / "recordings"


@pytest.fixture(params=["stored", "read"])
def figures_from(request, monkeypatch):
    """Summaries from the writer's `bus_stats` records, or from reading every block."""
    if request.param == "read":
        monkeypatch.setattr(recording_info, "_stored_figures", lambda *args: None)
    return request.param


def _frames(intervals_ns: list[np.ndarray], names: tuple[str, ...]) -> RawFrames:
    """One bus per interval array: frame k + 1 follows frame k by intervals[k]; ID 0x100,
    every 7th frame the extended ID 0x1ABCDEF, every 50th an error frame."""
    ts, bus = [], []
    for i, dt in enumerate(intervals_ns):
        ts.append(START_NS + np.concatenate([[0], np.cumsum(dt)]).astype(np.int64))
        bus.append(np.full(dt.size + 1, i, np.uint16))
    ts, bus = np.concatenate(ts), np.concatenate(bus)
    order = np.argsort(ts, kind="stable")
    ts, bus = ts[order], bus[order]
    n = ts.size
    k = np.arange(n)
    ext = k % 7 == 0
    ids = np.where(ext, 0x1ABCDEF, 0x100).astype(np.uint32)
    flags = (np.where(ext, FLAG_EXTENDED, 0) | np.where(k % 50 == 0, FLAG_ERROR, 0)).astype(
        np.uint8)
    length = np.full(n, 8, np.uint8)
    return RawFrames.from_matrix(ts, ids, flags, length.copy(), length, np.zeros((n, 8), np.uint8), bus,
                     list(names))


def _sessions_intervals() -> tuple[list[np.ndarray], tuple[str, ...]]:
    fast = np.full(5000, 1 * MS)
    fast[2000] = 600 * MS  # > 0.5 s and 10 x 1 ms: a gap
    slow = np.full(200, 100 * MS)  # median 0.1 s: a gap must exceed 1.0 s
    slow[50], slow[120] = 800 * MS, 1500 * MS
    k = 300  # mixed: 300 intervals of 10 ms, 300 long ones: median (10 + 200) / 2 ms
    mixed = np.concatenate([np.full(k, 10 * MS), np.full(k - 2, 200 * MS),
                            [1000 * MS, 1100 * MS]])
    mixed = np.random.default_rng(3).permutation(mixed)
    return [fast, slow, mixed], ("fast", "slow", "mixed")


def _gap(intervals: np.ndarray, i: int) -> dict:
    return {"at_s": int(intervals[:i].sum()) / 1e9, "length_s": int(intervals[i]) / 1e9}


def test_gaps_ids_and_errors(tmp_path, figures_from):
    intervals, names = _sessions_intervals()
    frames = _frames(intervals, names)
    path = tmp_path / "gaps.mcap"
    write_recording(path, frames, decode=False, block_frames=64)
    buses = summarize(path)["buses"]
    fast, slow, mixed = intervals
    assert buses["fast"]["gaps"] == [_gap(fast, 2000)]
    assert buses["slow"]["gaps"] == [_gap(slow, 120)]  # 0.8 s is under 10 x the median
    long_one = int(np.flatnonzero(mixed == 1100 * MS)[0])  # over 1.05 s; 1.0 s is not
    assert buses["mixed"]["gaps"] == [_gap(mixed, long_one)]
    for i, name in enumerate(names):
        rows = np.flatnonzero(frames.bus == i)
        ext = int(np.count_nonzero(frames.flags[rows] & FLAG_EXTENDED))
        assert buses[name]["frames"] == rows.size
        assert buses[name]["frames_per_id"] == {"100": rows.size - ext, "01ABCDEFx": ext}
        assert buses[name]["error_frames"] == int(
            np.count_nonzero(frames.flags[rows] & FLAG_ERROR))
        assert buses[name]["duration_s"] == int(intervals[i].sum()) / 1e9
    assert summarize(path, max_gaps=0)["buses"]["fast"]["gaps"] == []


def test_blocks_out_of_time_order_summarise_as_sorted(tmp_path, figures_from):
    intervals, names = _sessions_intervals()
    frames = _frames(intervals, names)
    in_order = tmp_path / "sorted.mcap"
    write_recording(in_order, frames, decode=False, block_frames=64)
    shuffled = tmp_path / "shuffled.mcap"
    with RecordingWriter(shuffled) as w:
        for bus in names:
            w.add_bus(bus, decode=False)
        for index, bus in enumerate(names):
            rows = np.flatnonzero(frames.bus == index)
            blocks = [rows[s:s + 64] for s in range(0, rows.size, 64)]
            for block in blocks[1::2] + blocks[0::2]:  # odd blocks first
                w.write_bus_frames(bus, frames.take(block))
    want, got = summarize(in_order)["buses"], summarize(shuffled)["buses"]
    for name in names:  # one step back in time per bus: from the last odd block to block 0
        assert (want[name]["time_backsteps"], got[name]["time_backsteps"]) == (0, 1)
        got[name]["time_backsteps"] = 0
    assert got == want
    assert got["slow"]["gaps"] == [_gap(intervals[1], 120)]
    stored = {m.name: dict(m.metadata) for m in scan(shuffled).metadata}
    for name in names:  # out of order: the writer stores the order-free figures, info sorts
        record = stored[f"bus_stats.{name}"]
        assert "tally_version" not in record and "gaps" not in record
        assert record["time_backsteps"] == "1"
        assert record["frames"] == str(want[name]["frames"])


@pytest.mark.parametrize("recording", ["nedc-economic.mcap", "ece3-pt-dyno"])
def test_stored_figures_equal_reading_every_frame(recording, monkeypatch):
    """A rig recording (error and lost frames, CAN FD, bus load) and a 4-segment, 2-bus
    session: the summary from the stored records is the summary from the frames, and it
    reads no raw block."""
    from rigval.acquisition.session_files import open_session, summarize_session

    def summary():
        return summarize_session(open_session(RECORDINGS / recording))

    with monkeypatch.context() as m:
        m.setattr(recording_info, "_stored_figures", lambda *args: None)
        want = summary()
    monkeypatch.setattr(bus_tally, "iter_blocks", None)  # reading a block would fail
    got = summary()
    assert got == want
    assert all(b["bus_load_pct"] for part in got["segments"] for b in part["buses"].values())


def test_gap_rule_a_sequence_step_back_loses_nothing(tmp_path, figures_from):
    """Sequence numbers 0-9, 15-24 (5 lost), then 3-12 (a restart: counted, none lost), the
    times in order; `rigval info` and `read_bus_stats` agree."""
    from rigval.acquisition.bus_tally import read_bus_stats

    frames = _frames([np.full(29, MS)], ("rig",))
    path = tmp_path / "steps.mcap"
    with RecordingWriter(path) as w:
        w.add_bus("rig", decode=False)
        for start, sequence in ((0, 0), (10, 15), (20, 3)):
            w.write_bus_frames("rig", frames.take(np.arange(start, start + 10)), sequence)
    bus = summarize(path)["buses"]["rig"]
    assert (bus["lost_frames"], bus["sequence_backsteps"], bus["time_backsteps"]) == (5, 1, 0)
    assert bus["frames"] == 30
    stats = read_bus_stats(path)["rig"]
    assert (stats["sequence_gaps"], stats["sequence_backsteps"], stats["frames"]) == (5, 1, 30)
