"""The one vectorised decoder equals cantools frame by frame: short frames (allow_truncated),
signed/unsigned, big/little endian, scaled/unscaled, floats, value tables, multiplexing,
and cantools' int/float types; the decoded layer carries short frames the same way."""

from pathlib import Path

import cantools
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from rigval.acquisition.dbc import load_dbc
from rigval.acquisition.raw_frames import (
    FD_DLC_TO_LEN,
    FLAG_ERROR,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
    RawFrames,
)
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.acquisition.signal_decoder import decode_frames
from rigval.base.errors import RigvalError

DECODE_DBC = Path(__file__).resolve().parents[1] / "analysis" / "data" / "decode_test.dbc"
START_NS = 1_700_000_000_000_000_000


def _message_frames(message, data: np.ndarray, length: np.ndarray | None = None) -> RawFrames:
    """RawFrames of one DBC message from (n, W) payload rows (length: bytes per frame)."""
    n = data.shape[0]
    length = np.full(n, data.shape[1], np.uint8) if length is None else length.astype(np.uint8)
    flags = (FLAG_EXTENDED if message.is_extended_frame else 0) | (FLAG_FD if message.is_fd else 0)
    return RawFrames.from_matrix(
        timestamp_ns=START_NS + np.arange(n, dtype=np.int64) * 1000,
        arbitration_id=np.full(n, message.frame_id, np.uint32),
        flags=np.full(n, flags, np.uint8),
        dlc=np.searchsorted(FD_DLC_TO_LEN, length).astype(np.uint8),
        length=length,
        data=np.ascontiguousarray(data),
        bus=np.zeros(n, np.uint16),
        bus_names=["can0"],
    )


def _pages(message) -> list[int]:
    return sorted({i for s in message.signals for i in (s.multiplexer_ids or [])})


def _want(message, payload: bytes, mux_byte: int | None) -> dict:
    """cantools' decode (allow_truncated); for an unknown multiplexer page, which cantools
    rejects, the page number and the unmultiplexed signals (decoded with a known page put in,
    the multiplexer being one raw byte)."""
    try:
        return message.decode(payload, decode_choices=False, allow_truncated=True)
    except cantools.database.DecodeError:
        fixed = bytearray(payload)
        fixed[mux_byte] = _pages(message)[0]
        full = message.decode(bytes(fixed), decode_choices=False, allow_truncated=True)
        want = {k: v for k, v in full.items()
                if not message.get_signal_by_name(k).multiplexer_ids}
        mux = next(s.name for s in message.signals if s.is_multiplexer)
        return want | {mux: payload[mux_byte]}


def _short_frames(message, n: int, rng) -> tuple[np.ndarray, np.ndarray, int | None]:
    """Random payloads of 0 .. length+4 bytes (also longer than the message), zero past
    each frame's end; multiplexer pages known and unknown."""
    width = min(64, message.length + 4)
    length = rng.integers(0, width + 1, n)
    if not message.is_fd:
        length = np.minimum(length, 8)
    data = rng.integers(0, 256, (n, 64), dtype=np.uint8)
    mux_byte = None
    for sig in message.signals:
        if sig.is_multiplexer:
            assert sig.byte_order == "little_endian" and sig.start % 8 == 0 and sig.length == 8
            mux_byte = sig.start // 8
            data[:, mux_byte] = rng.choice([*_pages(message), 7], n)  # 7: an unknown page
    data[np.arange(64)[None, :] >= length[:, None]] = 0
    return data, length, mux_byte


def _same(got, want) -> bool:
    if isinstance(want, float) and np.isnan(want):
        return bool(np.isnan(got))
    return got == want


def test_equals_cantools_frame_by_frame_on_short_frames_with_types():
    db = cantools.database.load_file(str(DECODE_DBC))
    rng = np.random.default_rng(11)
    checked = absent = 0
    for message in db.messages:
        data, length, mux_byte = _short_frames(message, 300, rng)
        out = decode_frames(_message_frames(message, data, length), db)[message.name]
        assert out.timestamp_ns.size == 300  # short frames are decoded, not dropped
        for i in range(300):
            want = _want(message, bytes(data[i, : length[i]]), mux_byte)
            for sig in message.signals:
                mask = out.present[sig.name]
                present = True if mask is None else bool(mask[i])
                assert present == (sig.name in want), (message.name, sig.name, i)
                if not present:
                    assert np.isnan(out.floats(sig.name)[i])
                    absent += 1
                    continue
                got = out.values[sig.name][i].item()
                assert type(got) is type(want[sig.name]), (message.name, sig.name)
                assert _same(got, want[sig.name]), (message.name, sig.name, got, want[sig.name])
                checked += 1
    assert checked > 2000 and absent > 1000


def test_value_tables_stay_codes_that_name_cantools_labels():
    db = cantools.database.load_file(str(DECODE_DBC))
    message = db.get_message_by_name("FD64")
    state = message.get_signal_by_name("State")
    data = np.zeros((16, 64), np.uint8)
    data[:, 56] = np.arange(16)  # State: bits 448..451
    out = decode_frames(_message_frames(message, data), db)["FD64"]
    assert out.values["State"].dtype == np.int64
    for i in range(16):
        label = message.decode(bytes(data[i]), decode_choices=True)["State"]
        code = int(out.values["State"][i])
        assert code == i
        assert (state.choices[code] == label) if code in state.choices else (label == code)


def test_vectorised_decoder_equals_cantools_on_random_payloads(rig_db):
    rng = np.random.default_rng(7)
    for m in rig_db.messages:
        data = rng.integers(0, 256, (500, m.length), dtype=np.uint8)
        if m.is_multiplexed():
            data[:, 0] = rng.integers(0, 3, 500)  # includes an unknown page (2)
        out = decode_frames(_message_frames(m, data), rig_db)[m.name]
        for i in range(500):
            try:
                want = m.decode(data[i].tobytes(), decode_choices=False)
            except Exception:  # cantools rejects unknown multiplexer pages
                want = {s.name: out.floats(s.name)[i] for s in m.signals
                        if not s.multiplexer_ids}
            for name in out.values:
                col = out.floats(name)
                if name in want:
                    assert col[i] == float(want[name]), (m.name, name)
                else:
                    assert np.isnan(col[i]), (m.name, name)


def test_remote_error_and_other_bus_frames_are_skipped_and_time_sorted():
    db = load_dbc(DECODE_DBC)
    message = db.get_message_by_name("LE_Mixed")
    rng = np.random.default_rng(3)
    frames = _message_frames(message, rng.integers(0, 256, (6, 8), dtype=np.uint8))
    frames.flags[1] |= FLAG_REMOTE
    frames.flags[2] |= FLAG_ERROR
    frames.bus[3] = 1
    frames.bus_names = ["can0", "can1"]
    frames.timestamp_ns = frames.timestamp_ns[[5, 4, 3, 2, 1, 0]]
    out = decode_frames(frames, db, bus="can0")["LE_Mixed"]
    assert out.timestamp_ns.tolist() == frames.timestamp_ns[[5, 4, 0]].tolist()
    want = [message.decode(bytes(frames.data[i]))["Flag"] for i in (5, 4, 0)]
    assert out.values["Flag"].tolist() == want
    with pytest.raises(RigvalError, match="no bus 'nope'"):
        decode_frames(frames, db, bus="nope")


def test_decoded_layer_carries_short_frames_like_allow_truncated(tmp_path):
    """Frames shorter than their message reach the decoded layer with the signals that fit."""
    db = load_dbc(DECODE_DBC)
    rng = np.random.default_rng(5)
    parts = []
    for message in db.messages:
        data, length, mux_byte = _short_frames(message, 40, rng)
        parts.append((message, mux_byte, _message_frames(message, data, length)))
    path = tmp_path / "short.mcap"
    with RecordingWriter(path) as writer:
        writer.add_bus("can0", dbcs=[(DECODE_DBC.name, DECODE_DBC.read_text())])
        for _, _, frames in parts:
            writer.write_bus_frames("can0", frames)
    got: dict[str, list[dict]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, proto in reader.iter_decoded_messages(log_time_order=True):
            if channel.metadata.get("layer") == "decoded":
                fields = {d.name: v for d, v in proto.ListFields()}
                got.setdefault(channel.metadata["dbc_message"], []).append(fields)
    for message, mux_byte, frames in parts:
        rows = got[message.name]
        assert len(rows) == len(frames)  # none dropped for being short
        for i, have in enumerate(rows):
            payload = bytes(frames.data[i, : frames.length[i]])
            want = _want(message, payload, mux_byte)
            assert have.keys() == want.keys(), (message.name, i)
            for k, v in want.items():
                assert _same(have[k], float(v)), (message.name, k)
