"""The vectorised decoder equals cantools' decode_message for every signal of every frame."""

import math
from pathlib import Path

import cantools
import numpy as np
import pandas as pd
import pytest

from rigval.acquisition.dbc import canonical_names, load_dbc
from rigval.acquisition.raw_frames import (
    FD_DLC_TO_LEN,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
    RawFrames,
)
from rigval.analysis.decode import (
    canonical_series,
    decode_frames,
    decode_recording,
    to_long,
    value_tables,
)
from rigval.analysis.pipeline import read_rig_signals
from rigval.analysis.raster import StreamRaster
from rigval.base.errors import RigvalError
from rigval.base.signals import BY_NAME

DATA = Path(__file__).parent / "data"
RIG_DBC = Path(__file__).resolve().parents[2] / "acquisition" / "dbc" / "rig.dbc"


def _frames_for(db, n_per_message: int, seed: int, truncate: bool = False) -> RawFrames:
    """Random payloads for every message (valid multiplexer ids), interleaved in time."""
    rng = np.random.default_rng(seed)
    rows = []
    for msg in db.messages:
        data = rng.integers(0, 256, size=(n_per_message, 64), dtype=np.uint8)
        length = np.full(n_per_message, msg.length, np.uint8)
        if truncate:
            length = rng.integers(0, msg.length + 1, n_per_message).astype(np.uint8)
        data[np.arange(64)[None, :] >= length[:, None]] = 0
        for sig in msg.signals:
            if sig.is_multiplexer:  # a valid page number in every frame
                ids = sorted({i for s in msg.signals for i in (s.multiplexer_ids or [])})
                page = rng.choice(ids, n_per_message)
                assert sig.byte_order == "little_endian" and sig.start % 8 == 0
                data[:, sig.start // 8] = page
        flags = np.uint8(
            (FLAG_EXTENDED if msg.is_extended_frame else 0) | (FLAG_FD if msg.is_fd else 0)
        )
        dlc = np.searchsorted(FD_DLC_TO_LEN, length).astype(np.uint8)
        rows.append((msg.frame_id, flags, dlc, length, data))
    n = n_per_message * len(rows)
    order = rng.permutation(n)

    def cat(k):
        parts = [np.broadcast_to(r[k], (n_per_message,) + np.shape(r[k])[1:]) for r in rows]
        return np.concatenate(parts)[order]

    return RawFrames.from_matrix(
        timestamp_ns=np.arange(n, dtype=np.int64) * 1000 + 1_700_000_000_000_000_000,
        arbitration_id=np.concatenate([np.full(n_per_message, r[0], np.uint32) for r in rows])[
            order
        ],
        flags=np.concatenate([np.full(n_per_message, r[1], np.uint8) for r in rows])[order],
        dlc=cat(2),
        length=cat(3),
        data=np.ascontiguousarray(cat(4)),
        bus=np.zeros(n, np.uint16),
        bus_names=["can0"],
    )


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _check_equal_to_cantools(db, frames: RawFrames, truncated: bool):
    decoded = decode_frames(frames, db)
    by_key = {(m.frame_id, m.is_extended_frame): m for m in db.messages}
    checked = 0
    for msg in db.messages:
        df = decoded[msg.name]
        want_rows = np.flatnonzero(
            (frames.arbitration_id == msg.frame_id)
            & (((frames.flags & FLAG_EXTENDED) != 0) == msg.is_extended_frame)
        )
        assert df["timestamp_ns"].tolist() == frames.timestamp_ns[want_rows].tolist()
        for row, i in enumerate(want_rows):
            payload = bytes(frames.data[i, : frames.length[i]])
            want = (
                by_key[(msg.frame_id, msg.is_extended_frame)].decode(
                    payload, decode_choices=False, allow_truncated=truncated
                )
                if truncated
                else db.decode_message(msg.frame_id, payload, decode_choices=False)
            )
            for sig in msg.signals:
                got = df[sig.name].iat[row]
                if sig.name in want:
                    got_py = got.item() if hasattr(got, "item") else got
                    assert _same(got_py, want[sig.name]), (msg.name, sig.name, got, want[sig.name])
                    checked += 1
                else:
                    assert pd.isna(got), (msg.name, sig.name, got)
    assert checked > 0


@pytest.mark.parametrize("path", ["decode_test.dbc", "rig.dbc"])
def test_equals_cantools_on_random_payloads(path):
    file = DATA / path if path != "rig.dbc" else RIG_DBC
    if not file.exists():
        pytest.skip("rig.dbc not in the tree yet")
    db = cantools.database.load_file(str(file))
    _check_equal_to_cantools(db, _frames_for(db, 300, seed=1), truncated=False)


def test_truncated_frames_decode_like_allow_truncated():
    db = cantools.database.load_file(str(DATA / "decode_test.dbc"))
    _check_equal_to_cantools(db, _frames_for(db, 200, seed=2, truncate=True), truncated=True)


def test_dtypes_value_tables_canonical_and_long_table():
    db = load_dbc(DATA / "decode_test.dbc")
    frames = _frames_for(db, 20, seed=3)
    decoded = decode_frames(frames, db)
    assert decoded["FD64"]["State"].dtype == np.int64  # a code, not a label
    assert decoded["FD64"]["U64"].dtype == np.uint64
    assert decoded["Muxed"]["P0B"].dtype == "Int64"  # integer, absent on other pages
    assert decoded["LE_Mixed"]["Scaled"].dtype == np.float64
    assert value_tables(db)[("FD64", "State")] == {0: "Off", 1: "Ready", 2: "Run", 15: "Fault"}
    assert canonical_names(db) == {
        ("LE_Mixed", "Scaled"): "motor_speed_rpm",
        ("Muxed", "P0A"): "soc_pct",
    }
    series = canonical_series(decoded, db)
    page0 = decoded["Muxed"]["Page"] == 0
    assert series["soc_pct"][1].size == int(page0.sum())
    assert (
        decoded["LE_Mixed"]["time_s"].iat[0]
        == (frames.timestamp_ns[frames.arbitration_id == 100][0] - frames.timestamp_ns[0]) / 1e9
    )
    long = to_long(decoded)
    assert set(long.columns) == {"timestamp_ns", "time_s", "message", "signal", "value"}
    assert long["timestamp_ns"].is_monotonic_increasing


def test_remote_frames_and_unknown_ids_are_skipped():
    db = load_dbc(DATA / "decode_test.dbc")
    frames = _frames_for(db, 10, seed=4)
    frames.flags[frames.arbitration_id == 100] |= FLAG_REMOTE
    frames.arbitration_id[frames.arbitration_id == 200] = 0x7FF
    decoded = decode_frames(frames, db)
    assert "LE_Mixed" not in decoded and "BE_Mixed" not in decoded


def test_bad_dbc_is_a_rigval_error(tmp_path):
    bad = tmp_path / "bad.dbc"
    bad.write_text("BO_ this is not a dbc")
    with pytest.raises(RigvalError):
        load_dbc(bad)
    with pytest.raises(RigvalError):
        load_dbc(tmp_path / "missing.dbc")


def _write(path, frames, dbc_file, chunk_bytes: int = 4 << 20):
    from rigval.acquisition.recording_writer import RecordingWriter

    with RecordingWriter(path, chunk_bytes=chunk_bytes) as writer:
        writer.add_bus("can0", dbcs=[(dbc_file.name, dbc_file.read_text())], decode=False)
        for start in range(0, len(frames), 500):
            rows = np.arange(start, min(start + 500, len(frames)))
            writer.write_bus_frames("can0", frames.take(rows))


@pytest.mark.parametrize("truncate", [False, True])
def test_decode_recording_equals_decode_frames(tmp_path, truncate):
    db = load_dbc(DATA / "decode_test.dbc")
    frames = _frames_for(db, 300, seed=5, truncate=truncate)  # unaligned packed offsets
    path = tmp_path / "run.mcap"
    _write(path, frames, DATA / "decode_test.dbc")
    from_file = decode_recording(path)
    in_memory = decode_frames(frames, db)
    assert from_file.keys() == in_memory.keys()
    for name, df in in_memory.items():
        pd.testing.assert_frame_equal(from_file[name], df)


def test_decode_torn_recording_keeps_complete_chunks(tmp_path):
    db = load_dbc(DATA / "decode_test.dbc")
    frames = _frames_for(db, 1000, seed=6)
    path = tmp_path / "run.mcap"
    _write(path, frames, DATA / "decode_test.dbc", chunk_bytes=16 << 10)
    raw = path.read_bytes()
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(raw[: int(len(raw) * 0.6)])
    decoded = decode_recording(torn)
    n = sum(len(df) for df in decoded.values())
    assert 0 < n < len(frames)
    full = decode_frames(frames, db)
    for name, df in decoded.items():  # a prefix of the full decode, message by message
        pd.testing.assert_frame_equal(df, full[name].iloc[: len(df)].reset_index(drop=True))


def _out_of_order(frames: RawFrames, block: int) -> RawFrames:
    """The frames with their times moved block by block (later blocks first, ties across
    blocks): decoding group by group must still give the one stable time order."""
    starts = np.arange(0, len(frames), block)
    shift = (starts.size - 1 - np.arange(starts.size)) * (block // 2) * 1000
    ts = frames.timestamp_ns.copy()
    for k, lo in enumerate(starts):
        ts[lo:lo + block] += shift[k]
    ts -= ts % 2000  # pairs of equal times
    return RawFrames.from_matrix(ts, frames.arbitration_id, frames.flags, frames.dlc, frames.length,
                     frames.data, frames.bus, frames.bus_names)


@pytest.mark.parametrize("group_frames", [700, 10**9])
def test_grouped_decode_equals_decoding_at_once(tmp_path, monkeypatch, group_frames):
    from rigval.acquisition import session_samples

    monkeypatch.setattr(session_samples, "SLICE_FRAMES", group_frames)  # blocks of 500
    db = load_dbc(RIG_DBC)
    frames = _out_of_order(_frames_for(db, 400, seed=8, truncate=True), 500)
    path = tmp_path / "run.mcap"
    _write(path, frames, RIG_DBC)
    in_memory = decode_frames(frames, db)
    from_file = decode_recording(path)
    assert from_file.keys() == in_memory.keys()
    for name, df in in_memory.items():
        pd.testing.assert_frame_equal(from_file[name], df)
    # the analysis' raster, decoded slice by slice in time order, equals the raster of the
    # in-memory decode's canonical samples
    rig, _, info = read_rig_signals(path, [])
    want = canonical_series(in_memory, db, "timestamp_ns")
    stream = StreamRaster({name: BY_NAME[name].kind for name in want})
    for name, (ts, y) in want.items():
        stream.add(name, ts, y)
    expected = stream.finish()
    assert info["decoded_frames"] == sum(len(df) for df in in_memory.values())
    assert rig.columns.keys() == expected.columns.keys() and want
    np.testing.assert_array_equal(rig.time_s, expected.time_s)
    for name, values in expected.columns.items():
        np.testing.assert_array_equal(rig.columns[name], values)
        assert rig.samples[name] == want[name][0].size
