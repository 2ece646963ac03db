"""The MCAP recording: decoded layer = cantools, official readers, truncation, recovery,
write errors, metadata, attachments, DBCs per bus, bus statistics."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader
from mcap_protobuf.decoder import DecoderFactory

from rigval.acquisition.bus_tally import read_bus_stats
from rigval.acquisition.raw_frames import FLAG_EXTENDED
from rigval.acquisition.recording_format import raw_topic
from rigval.acquisition.recording_reader import (
    read_attachments,
    read_blocks,
    read_bus_dbcs,
    read_metadata,
    read_raw,
    scan,
)
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.acquisition.recover import recover
from rigval.base.errors import RigvalError
from tests.acquisition.conftest import write_in_blocks
from tests.acquisition.format_suite import assert_frames_equal, random_frames

MCAP_JS = Path(os.environ.get("RIGVAL_MCAP_JS", "/tmp/mcapjs")) / "node_modules"


def test_raw_layer_round_trips(rig_recording, rig_traffic):
    assert_frames_equal(read_raw(rig_recording), rig_traffic)
    dyno = read_raw(rig_recording, bus="dyno")
    assert dyno.bus_names == ["dyno"] and len(dyno) == int((rig_traffic.bus == 1).sum())


def test_unknown_bus_is_one_line(rig_recording):
    with pytest.raises(RigvalError, match="no bus 'nope'"):
        read_raw(rig_recording, bus="nope")


def test_decoded_layer_equals_cantools(rig_recording, rig_traffic, rig_db):
    """Every decoded message, read with the mcap protobuf decoder, equals cantools' decode."""
    expected: dict[str, list[tuple[int, dict]]] = {}
    by_id = {(m.frame_id, m.is_extended_frame): m for m in rig_db.messages}
    for i in np.flatnonzero(rig_traffic.bus == 0):
        key = (int(rig_traffic.arbitration_id[i]), bool(rig_traffic.flags[i] & FLAG_EXTENDED))
        m = by_id[key]
        values = m.decode(rig_traffic.data[i, :m.length].tobytes(), decode_choices=False)
        expected.setdefault(m.name, []).append((int(rig_traffic.timestamp_ns[i]), values))
    got: dict[str, list[tuple[int, dict]]] = {}
    with open(rig_recording, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, proto in reader.iter_decoded_messages(log_time_order=False):
            if not channel.topic.startswith("/can/powertrain/") or channel.topic.endswith("/raw"):
                continue
            fields = {d.name: v for d, v in proto.ListFields()}
            got.setdefault(channel.metadata["dbc_message"], []).append((message.log_time, fields))
    assert set(got) == set(expected)
    for name, rows in expected.items():
        rows_got = sorted(got[name], key=lambda r: r[0])
        assert [t for t, _ in rows_got] == [t for t, _ in rows]
        for (_, want), (_, have) in zip(rows, rows_got, strict=True):
            assert have == {k: float(v) for k, v in want.items()}, name


def test_channel_metadata_carries_units_and_canonical_names(rig_recording):
    index = scan(rig_recording)
    ch = next(c for c in index.channels.values() if c.topic == "/can/powertrain/MCU_Power")
    assert ch.metadata["unit.DcCurrent"] == "A"
    assert ch.metadata["canonical.DcCurrent"] == "dc_current_a"
    tcu = next(c for c in index.channels.values() if c.topic == "/can/powertrain/TCU_Status")
    assert "2=Closed" in tcu.metadata["choices.Clutch1State"]


def test_official_python_reader_seeking_and_streaming(rig_recording):
    ours = scan(rig_recording).message_counts()
    with open(rig_recording, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        seeking = {}
        for _, channel, _ in reader.iter_messages():
            seeking[channel.id] = seeking.get(channel.id, 0) + 1
        assert summary.statistics.message_count == sum(seeking.values())
        assert {m.name for m in reader.iter_metadata()} >= {"session", "bus.powertrain"}
    with open(rig_recording, "rb") as f:
        streaming = {}
        for _, channel, _ in NonSeekingReader(f, validate_crcs=True).iter_messages():
            streaming[channel.id] = streaming.get(channel.id, 0) + 1
    assert seeking == streaming == ours


@pytest.mark.skipif(not shutil.which("node") or not (MCAP_JS / "@mcap/core").is_dir(),
                    reason="node or @mcap/core missing (npm install @mcap/core fzstd in "
                    "$RIGVAL_MCAP_JS, default /tmp/mcapjs)")
def test_official_typescript_reader(rig_recording):
    script = Path(__file__).with_name("mcap_validate.js")
    out = subprocess.run(["node", str(script), str(rig_recording)], capture_output=True,
                         text=True, env={**os.environ, "NODE_PATH": str(MCAP_JS)}, check=True)
    result = json.loads(out.stdout)
    index = scan(rig_recording)
    want = {index.channels[c].topic: n for c, n in index.message_counts().items()}
    assert result["indexed"]["counts"] == want
    assert result["streamed"]["counts"] == want and result["streamed"]["done"]
    assert result["indexed"]["attachments"] == ["rig.dbc"]


RERUN = shutil.which("rerun") or (
    str(Path(os.sys.executable).with_name("rerun"))
    if Path(os.sys.executable).with_name("rerun").exists() else None)


@pytest.mark.skipif(RERUN is None, reason="rerun CLI not installed")
def test_rerun_imports_decoded_fields_as_float_columns(rig_recording, tmp_path):
    rrd = tmp_path / "rig.rrd"
    subprocess.run([RERUN, "mcap", "convert", str(rig_recording), "-o", str(rrd)],
                   capture_output=True, check=True)
    out = subprocess.run([RERUN, "rrd", "print", "-vv", str(rrd)], capture_output=True,
                         text=True, check=True).stdout
    assert ('Struct("DcVoltage": Float64, "DcCurrent": Float64, "DcPower": Float64, '
            '"MCU_PowerCounter": Float64)') in out
    assert "index_name: message_log_time" in out


def test_metadata_attachments_dbcs_and_stats(rig_recording, rig_traffic):
    meta = read_metadata(rig_recording)
    assert meta["session"] == {"cycle": "UDDS", "operator": "tester"}
    assert meta["bus.dyno"]["dbc"] == "rig.dbc"
    assert list(read_attachments(rig_recording)) == ["rig.dbc"]  # deduplicated
    dbcs = read_bus_dbcs(rig_recording)
    assert set(dbcs) == {"powertrain", "dyno"}
    assert dbcs["dyno"].get_message_by_name("DYNO_Shaft").is_extended_frame
    stats = read_bus_stats(rig_recording)
    assert stats["powertrain"]["frames"] == int((rig_traffic.bus == 0).sum())
    assert stats["powertrain"]["sequence_gaps"] == 0


def _truncated_copies(path: Path, tmp_path: Path, cuts: int = 25):
    data = path.read_bytes()
    for k, cut in enumerate(np.linspace(9, len(data) - 1, cuts).astype(int)):
        out = tmp_path / f"cut{k}.mcap"
        out.write_bytes(data[:cut])
        yield cut, out


def test_truncated_file_reads_complete_chunks_as_a_prefix(rig_recording, tmp_path):
    full = read_blocks(rig_recording)
    total = sum(b.length.size for b in full)
    counts = []
    for _cut, path in _truncated_copies(rig_recording, tmp_path):
        blocks = read_blocks(path)
        assert len(blocks) <= len(full)
        for got, want in zip(blocks, full, strict=False):
            assert got.first_sequence == want.first_sequence and got.bus == want.bus
            np.testing.assert_array_equal(got.timestamp_ns, want.timestamp_ns)
        counts.append(len(read_raw(path)))  # no flag needed, never raises
    assert counts == sorted(counts) and counts[-1] == total
    assert any(0 < n < total for n in counts)


def test_recover_rebuilds_a_complete_file(rig_recording, tmp_path):
    data = rig_recording.read_bytes()
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(data[: int(len(data) * 0.6)])
    expected = read_raw(torn)
    fixed = tmp_path / "fixed.mcap"
    result = recover(torn, fixed)
    assert result.frames == len(expected) > 0 and not result.was_complete
    assert scan(fixed).complete
    assert_frames_equal(read_raw(fixed), expected)
    with open(fixed, "rb") as f:
        reader = make_reader(f)
        n_raw = sum(1 for _ in reader.iter_messages(topics=[raw_topic("powertrain")]))
    assert n_raw == len([b for b in read_blocks(torn) if b.bus == "powertrain"])
    assert read_metadata(fixed)["session"]["cycle"] == "UDDS"
    assert read_bus_stats(fixed)["dyno"]["recovered"] == "true"


class _FailingFile:
    """A file that fails with ENOSPC after `limit` bytes, like a full disk."""

    def __init__(self, path: Path, limit: int):
        self._f = open(path, "ab")  # noqa: SIM115 - keeps the header already written
        self.limit = limit

    def write(self, data):
        if self._f.tell() + len(data) > self.limit:
            raise OSError(28, "No space left on device")
        return self._f.write(data)

    def flush(self):
        self._f.flush()

    def close(self):
        self._f.close()

    def fileno(self):
        return self._f.fileno()


def test_write_error_is_one_line_and_keeps_written_data_readable(tmp_path, rig_traffic):
    path = tmp_path / "full.mcap"
    writer = RecordingWriter(path)
    writer._file.close()
    writer._file = _FailingFile(path, 60_000)
    writer._w._stream = writer._file
    writer.add_bus("powertrain", config={"interface": "virtual"})
    one = random_frames(20_000, seed=2, buses=("powertrain",))
    with pytest.raises(RigvalError, match="No space left on device") as info:
        for start in range(0, len(one), 1000):
            writer.write_bus_frames("powertrain", one.take(slice(start, start + 1000)))
            writer.close_chunk()
    assert "\n" not in str(info.value)
    with pytest.raises(RigvalError, match="earlier write error"):
        writer.write_bus_frames("powertrain", one.take(slice(0, 10)))
    writer.close()
    frames = read_raw(path)
    assert 0 < len(frames) < len(one)
    assert_frames_equal(frames, one.take(slice(0, len(frames))))


def test_unwritable_output_is_one_line(tmp_path):
    with pytest.raises(RigvalError, match="cannot write") as info:
        RecordingWriter(tmp_path / "no-such-dir" / "x.mcap")
    assert "\n" not in str(info.value)


def test_not_an_mcap_file(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"hello world, not mcap")
    with pytest.raises(RigvalError, match="not an MCAP file"):
        read_raw(bad)


def test_time_bounded_chunks(tmp_path, rig_traffic):
    """Blocks written with close_chunk() each land in their own chunk on disk."""
    path = tmp_path / "chunks.mcap"
    with RecordingWriter(path) as w:
        for bus in rig_traffic.bus_names:
            w.add_bus(bus)
        write_in_blocks(w, rig_traffic, 0.5)
    index = scan(path)
    assert len(index.chunks) == 8  # 4 s / 0.5 s, one raw chunk each (no decoded layer)


def test_long_gaps_in_a_block_keep_exact_timestamps(tmp_path):
    """Deltas beyond int32 (> 2.1 s, an idle bus) switch the block to int64 deltas."""
    frames = random_frames(1000, seed=5, buses=("can0",))
    frames.timestamp_ns[500:] += 5_000_000_000
    path = tmp_path / "gaps.mcap"
    from rigval.acquisition.recording_writer import write_recording

    write_recording(path, frames, block_frames=400)
    assert_frames_equal(read_raw(path), frames)
