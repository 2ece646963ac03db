"""Damaged recordings: a middle chunk with flipped compressed bytes, a bad CRC, a broken
record length inside, or a stream cut short. Readers stop with one line naming the chunk;
info lists it and the rest; recover keeps every other chunk exactly (and the intact records
before the damage); --skip-damaged analyses/exports the rest and names the gap."""

import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import zstandard

from rigval.acquisition.mcap_chunks import ChunkRef
from rigval.acquisition.recording_format import DecodedBlock
from rigval.acquisition.recording_reader import (
    frames_from_blocks,
    iter_chunks,
    read_raw,
    scan,
)
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.cli.main import main
from tests.acquisition.format_suite import assert_frames_equal

FIXTURE = Path(__file__).resolve().parents[2] / "recordings" / "nedc-economic.mcap"
SECONDS = 120  # of the fixture's drive
CHUNK_S = 30  # a raw and a decoded chunk every 30 s: 4 of each, ~270 kB of raw records each
KINDS = ("flipped", "bad_crc", "record_length", "truncated")


@pytest.fixture(scope="module")
def original(tmp_path_factory) -> Path:
    """120 s of the NEDC fixture in 1 s blocks (decoded layer on), with bus statistics."""
    from rigval.acquisition.recording_reader import read_attachments, read_metadata

    frames = read_raw(FIXTURE)
    meta = read_metadata(FIXTURE)
    ts = frames.timestamp_ns
    t0 = int(ts[0])
    path = tmp_path_factory.mktemp("damaged") / "original.mcap"
    written = 0
    with RecordingWriter(path) as w:
        w.add_session_metadata(meta["session"])
        w.add_bus("rig", dbcs=[("rig.dbc", read_attachments(FIXTURE)["rig.dbc"].decode())],
                  config=meta["bus.rig"])
        for second in range(SECONDS):
            rows = np.flatnonzero((ts >= t0 + second * 10**9) & (ts < t0 + (second + 1) * 10**9))
            w.write_bus_frames("rig", frames.take(rows))
            written += rows.size
            if (second + 1) % CHUNK_S == 0:
                w.close_chunk()
        w.write_bus_stats("rig", {"frames": written, "error_frames": 0, "lost_frames": 0})
    return path


def _chunks(path: Path) -> list[tuple[ChunkRef, list[DecodedBlock], int]]:
    """(ref, raw blocks, messages) of every chunk the reader keeps, in file order."""
    index = scan(path, skip_damaged=True)
    raw = set(index.raw_channels())
    out = []
    for records in iter_chunks(index):
        starts, cids, _, sizes = records.messages()
        blocks = [DecodedBlock(records.data[s + 31:s + n])
                  for s, c, n in zip(starts.tolist(), cids.tolist(), sizes.tolist(), strict=True)
                  if c in raw]
        out.append((records.ref, blocks, len(starts)))
    return out


def _target(original: Path) -> ChunkRef:
    """The second raw-layer chunk: one in the middle of the file."""
    index = scan(original)
    raw = set(index.raw_channels())
    return [ref for ref in index.chunks if ref.channels.keys() & raw][1]


def _records_span(data: bytes, ref: ChunkRef) -> tuple[int, int]:
    """File offsets of a chunk's compressed records."""
    name_len = struct.unpack_from("<I", data, ref.body_offset + 28)[0]
    start = ref.body_offset + 32 + name_len + 8
    return start, start + struct.unpack_from("<Q", data, start - 8)[0]


def _damage(original: Path, kind: str, out: Path) -> Path:
    data = bytearray(original.read_bytes())
    ref = _target(original)
    a, b = _records_span(data, ref)
    if kind == "flipped":  # garbage in the middle of the compressed stream
        data[(a + b) // 2:(a + b) // 2 + 16] = bytes(x ^ 0xA5 for x in data[(a + b) // 2:][:16])
    elif kind == "bad_crc":
        data[ref.body_offset + 24] ^= 0xFF
    elif kind == "truncated":  # the stream cut at 60 %, the rest zeroed (record sizes kept)
        cut = a + (b - a) * 6 // 10
        data[cut:b] = bytes(b - cut)
    else:  # the third record's length runs past the chunk; CRC made to match
        records = bytearray(zstandard.ZstdDecompressor().decompress(bytes(data[a:b])))
        third = 0
        for _ in range(2):
            third += 9 + struct.unpack_from("<Q", records, third + 1)[0]
        struct.pack_into("<Q", records, third + 1, 1 << 40)
        packed = zstandard.ZstdCompressor(level=19).compress(bytes(records))
        assert len(packed) <= b - a
        struct.pack_into("<I", data, ref.body_offset + 24, zlib.crc32(records))
        struct.pack_into("<Q", data, a - 8, len(packed))  # the record keeps its size: padded
        data[a:b] = packed + bytes(b - a - len(packed))
    out.write_bytes(bytes(data))
    return out


@pytest.fixture(scope="module")
def damaged(original, tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("copies")
    return {kind: _damage(original, kind, folder / f"{kind}.mcap") for kind in KINDS}


def _expected(original: Path, copy: Path):
    """(chunks of the original, the damaged chunk's number, blocks of it the reader keeps)."""
    before = _chunks(original)
    ref = _target(original)
    kept = next(blocks for r, blocks, _ in _chunks(copy) if r.number == ref.number)
    return before, ref, kept


def test_damaged_chunk_keeps_exactly_a_prefix_of_its_blocks(original, damaged):
    for kind, copy in damaged.items():
        before, ref, kept = _expected(original, copy)
        blocks = before[ref.number][1]
        assert len(kept) < len(blocks), kind
        for got, want in zip(kept, blocks, strict=False):
            assert got.first_sequence == want.first_sequence, kind
            np.testing.assert_array_equal(got.timestamp_ns, want.timestamp_ns)
            np.testing.assert_array_equal(got.packed_data, want.packed_data)
        if kind == "bad_crc":
            assert kept == []  # a CRC mismatch says nothing about where: nothing kept
        if kind == "record_length":
            assert len(kept) == 2  # the records before the broken one
        if kind == "truncated":
            assert len(kept) > 0  # zstd's streaming output before the cut


def _one_line_error(text: str, command: str) -> str:
    lines = [line for line in text.splitlines() if line.startswith(f"rigval {command}:")]
    assert len(lines) == 1 and "Traceback" not in text, text
    return lines[0]


def _names_the_chunk(line: str, copy: Path, ref: ChunkRef, t0_ns: int) -> None:
    assert f"{copy}: damaged chunk #{ref.number} at byte {ref.offset}" in line
    start_s, end_s = (ref.start_ns - t0_ns) / 1e9, (ref.end_ns - t0_ns) / 1e9
    assert f"{start_s:.3f}-{end_s:.3f} s" in line
    assert f"rigval recover {copy} -o OUT.mcap" in line


@pytest.mark.parametrize("kind", KINDS)
def test_readers_stop_with_one_line_naming_the_chunk(original, damaged, kind, tmp_path, capsys):
    copy = damaged[kind]
    ref = _target(original)
    t0 = scan(original).chunks[0].start_ns
    for command, argv in (
            ("info", ["info", str(copy)]),
            ("export", ["export", str(copy), "-o", str(tmp_path / "out.log")]),
            ("export", ["export", str(copy), "--signals", "-o", str(tmp_path / "out.csv")]),
            ("analyze", ["analyze", str(copy), "--sim", "none", "--out", str(tmp_path / "a")])):
        assert main(argv) == 2, argv
        out, err = capsys.readouterr()
        _names_the_chunk(_one_line_error(err, command), copy, ref, t0)
    assert not (tmp_path / "out.log").exists() and not (tmp_path / "a").exists()


@pytest.mark.parametrize("kind", KINDS)
def test_info_lists_the_damaged_chunk_and_the_rest(original, damaged, kind, capsys):
    copy = damaged[kind]
    before, ref, kept = _expected(original, copy)
    assert main(["info", "--json", str(copy)]) == 2
    summary = json.loads(capsys.readouterr().out)
    [entry] = summary["damaged_chunks"]
    lost_blocks = before[ref.number][1][len(kept):]
    lost = sum(b.length.size for b in lost_blocks)
    assert entry["chunk"] == ref.number and entry["offset"] == ref.offset
    assert (entry["start_ns"], entry["end_ns"]) == (ref.start_ns, ref.end_ns)
    assert entry["held"] == {"raw blocks of bus rig": CHUNK_S}
    assert entry["kept"] == ({"raw blocks of bus rig": len(kept)} if kept else {})
    assert entry["frames_lost"] == {"rig": lost}  # the writer's statistics minus frames read
    total = sum(b.length.size for _, blocks, _ in before for b in blocks)
    assert summary["buses"]["rig"]["frames"] == total - lost
    assert len(summary["decoded_channels"]) == len(scan(original).channels) - 1
    assert main(["info", str(copy)]) == 2
    text = capsys.readouterr().out
    assert "DAMAGED: 1 chunk(s)" in text and f"chunk #{ref.number} at byte {ref.offset}" in text
    assert f"bus rig: {total - lost} frames" in text


@pytest.mark.parametrize("kind", KINDS)
def test_recover_keeps_every_other_chunk_exactly(original, damaged, kind, tmp_path, capsys):
    copy = damaged[kind]
    before, ref, kept = _expected(original, copy)
    fixed = tmp_path / "fixed.mcap"
    assert main(["recover", str(copy), "-o", str(fixed)]) == 0
    out = capsys.readouterr().out
    assert f"lost: chunk #{ref.number} at byte {ref.offset}" in out
    want = [(sum(b.length.size for b in blocks), n) for r, blocks, n in before
            if r.number != ref.number]
    if kept:  # the intact blocks before the damage become a chunk of their own
        want.insert(ref.number, (sum(b.length.size for b in kept), len(kept)))
    got = [(sum(b.length.size for b in blocks), n) for _, blocks, n in _chunks(fixed)]
    assert got == want
    assert scan(fixed).complete and not scan(fixed, skip_damaged=True).damaged
    blocks = [b for r, bl, _ in before for b in (kept if r.number == ref.number else bl)]
    assert_frames_equal(read_raw(fixed), frames_from_blocks(blocks, ["rig"]))


def test_recover_refuses_to_write_over_its_input(damaged, capsys):
    copy = damaged["truncated"]
    data = copy.read_bytes()
    assert main(["recover", str(copy), "-o", str(copy)]) == 2
    assert "is the input" in _one_line_error(capsys.readouterr().err, "recover")
    assert copy.read_bytes() == data


@pytest.mark.parametrize("kind", KINDS)
def test_skip_damaged_exports_the_rest_and_names_the_gap(original, damaged, kind, tmp_path,
                                                          capsys):
    copy = damaged[kind]
    before, ref, kept = _expected(original, copy)
    out = tmp_path / "rest.log"
    assert main(["export", str(copy), "-o", str(out), "--skip-damaged"]) == 0
    err = capsys.readouterr().err
    assert f"note: skipped damaged chunk #{ref.number} at byte {ref.offset}" in err
    lost = sum(b.length.size for b in before[ref.number][1][len(kept):])
    total = sum(b.length.size for _, blocks, _ in before for b in blocks)
    assert f"{lost:,} frames of bus rig lost" in err
    assert len(out.read_text().splitlines()) == total - lost  # one line per frame


@pytest.fixture(scope="module")
def clean_report(original, tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("clean")
    assert main(["analyze", str(original), "--sim", "none", "--out", str(out)]) in (0, 1)
    return json.loads((out / "report.json").read_text())


@pytest.mark.parametrize("kind", ["bad_crc", "truncated"])
def test_skip_damaged_analyses_the_rest_and_warns_of_the_gap(original, damaged, clean_report,
                                                              kind, tmp_path):
    copy = damaged[kind]
    ref = _target(original)
    code = main(["analyze", str(copy), "--sim", "none", "--out", str(tmp_path / "a"),
                 "--skip-damaged"])
    assert code in (0, 1)  # the verdict of the default criteria, not an error
    report = json.loads((tmp_path / "a" / "report.json").read_text())
    gap = [w for w in report["warnings"] if w.startswith("damaged recording: skipped")]
    assert len(gap) == 1 and f"chunk #{ref.number} at byte {ref.offset}" in gap[0]
    assert 0 < report["recording"]["decoded_frames"] < clean_report["recording"]["decoded_frames"]
    assert not any(w.startswith("damaged") for w in clean_report["warnings"])


def test_without_a_summary_the_time_range_comes_from_the_chunk_header(original, damaged,
                                                                      tmp_path, capsys):
    data = damaged["bad_crc"].read_bytes()
    torn = tmp_path / "torn.mcap"  # cut inside the last chunk: no summary, a torn tail
    last = scan(original).chunks[-1]
    torn.write_bytes(data[:last.offset + 100])
    index = scan(torn)
    assert not index.complete and index.truncated_at == last.offset
    ref = _target(original)
    assert main(["info", str(torn)]) == 2
    _names_the_chunk(_one_line_error(capsys.readouterr().err, "info"), torn, ref,
                     index.chunks[0].start_ns)


def test_a_damaged_chunk_record_header_is_bridged_by_the_summary(original, tmp_path):
    data = bytearray(original.read_bytes())
    ref = _target(original)
    struct.pack_into("<BQ", data, ref.offset, 0xEE, 1 << 50)  # opcode and length garbage
    copy = tmp_path / "header.mcap"
    copy.write_bytes(bytes(data))
    assert_frames_equal(read_raw(copy), read_raw(original))  # the content checks out whole


def test_a_damaged_summary_falls_back_to_walking_the_records(original, tmp_path):
    data = bytearray(original.read_bytes())
    footer_at = len(data) - 8 - 29
    summary_start = struct.unpack_from("<Q", data, footer_at + 9)[0]
    data[summary_start + 20] ^= 0xFF  # the summary CRC no longer matches
    copy = tmp_path / "summary.mcap"
    copy.write_bytes(bytes(data))
    index = scan(copy)
    assert index.complete and [c.offset for c in index.chunks] == [
        c.offset for c in scan(original).chunks]
    assert_frames_equal(read_raw(copy), read_raw(original))


def _chunk_body(records: bytes, compression: str, packed: bytes) -> bytes:
    head = struct.pack("<QQQII", 1, 2, len(records), zlib.crc32(records), len(compression))
    return head + compression.encode() + struct.pack("<Q", len(packed)) + packed


@pytest.mark.parametrize("compression", ["", "lz4", "zstd"])
def test_a_chunk_damaged_from_mid_way_keeps_its_records_before(compression):
    """Uncompressed, lz4 and zstd chunks zeroed from mid-way keep only whole, untouched
    messages from before the damage (uncompressed: every one, not the one it begins in)."""
    import lz4.frame

    from rigval.acquisition.mcap_chunks import check_chunk
    from rigval.acquisition.mcap_records import message_records

    rng = np.random.default_rng(3)
    n, width = 2000, 200
    records = message_records(7, np.arange(n, dtype=np.uint64) * 1000,
                              rng.integers(0, 256, (n, width), dtype=np.uint8))
    pack = {"": bytes, "lz4": lz4.frame.compress,
            "zstd": zstandard.ZstdCompressor(level=1).compress}[compression]
    packed = bytearray(pack(records))
    zeroed = len(packed) // 2 + 100  # inside a record (uncompressed: its header intact)
    packed[zeroed:] = bytes(len(packed) - zeroed)
    ref = ChunkRef(0, 0, 0)
    got = check_chunk(ref, _chunk_body(records, compression, bytes(packed)))
    assert got.damage is not None
    starts, cids, log_times, sizes = got.messages()
    stride = 31 + width
    assert 0 < starts.size < n and (cids == 7).all()
    np.testing.assert_array_equal(starts, np.arange(starts.size) * stride)
    np.testing.assert_array_equal(log_times, np.arange(starts.size) * 1000)
    assert got.data[:starts.size * stride] == records[:starts.size * stride]
    if compression == "":
        assert starts.size == zeroed // stride  # every record that ends before the zeros
        assert got.damage.startswith("CRC mismatch, record opcode 0x00")
    intact = check_chunk(ref, _chunk_body(records, compression, pack(records)))
    assert intact.damage is None and intact.messages()[0].size == n
