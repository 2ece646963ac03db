"""Lenient DBCs (cantools' strict=False) decode equal to cantools, the choice travels with the
recording; imports and logging sessions keep every frame and count the ones that do not fit
their DBC message."""

import threading
import time

import can
import numpy as np
import pytest
from cantools.database.can import Message

from rigval.acquisition.bus_tally import read_bus_stats
from rigval.acquisition.dbc import load_dbc, load_dbc_text, rig_dbc_path
from rigval.acquisition.interchange.export_frames import write_frames
from rigval.acquisition.raw_frames import FLAG_EXTENDED, RawFrames
from rigval.acquisition.recording_info import format_summary, summarize
from rigval.acquisition.recording_reader import (
    read_attachments,
    read_bus_config,
    read_bus_dbcs,
    read_raw,
)
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.acquisition.signal_decoder import count_undecodable, decode_frames
from rigval.analysis.decode import decode_recording
from rigval.analysis.pipeline import read_rig_signals
from rigval.base.errors import RigvalError
from rigval.cli.main import main
from tests.acquisition.lenient_dbc_import import import_strict_then_lenient

START_NS = 1_767_261_600_000_000_000

# P/Q overlap (little-endian), B/C overlap (big-endian), L/M overlap across byte orders,
# R and S run past the message's 8 bytes (little- and big-endian)
LENIENT_DBC = '''VERSION ""
BU_: A
BO_ 1 X: 8 A
 SG_ P : 0|8@1+ (1,0) [0|0] "" A
 SG_ Q : 4|8@1- (0.5,-3) [0|0] "" A
 SG_ B : 23|16@0+ (1,0) [0|0] "" A
 SG_ C : 19|12@0- (2,1) [0|0] "" A
 SG_ R : 60|8@1+ (1,0) [0|0] "" A
BO_ 2 Y: 8 A
 SG_ L : 0|16@1+ (0.1,0) [0|0] "" A
 SG_ M : 7|8@0+ (1,0) [0|0] "" A
 SG_ S : 63|16@0- (1,0) [0|0] "" A
BO_ 3 V: 4 A
 SG_ L : 0|8@1+ (1,0) [0|0] "" A
 SG_ M : 7|8@0+ (1,0) [0|0] "" A
'''


def _frames(rows: list[tuple[int, bytes]], extended: set[int] = frozenset()) -> RawFrames:
    """Classic data frames (id, payload) 1 ms apart on bus can0."""
    n = len(rows)
    width = max([len(d) for _, d in rows] + [1])
    data = np.zeros((n, width), np.uint8)
    for i, (_, payload) in enumerate(rows):
        data[i, :len(payload)] = np.frombuffer(payload, np.uint8)
    lengths = np.array([len(d) for _, d in rows], np.uint8)
    flags = np.array([FLAG_EXTENDED if i in extended else 0 for i in range(n)], np.uint8)
    return RawFrames.from_matrix(START_NS + np.arange(n, dtype=np.int64) * 1_000_000,
                     np.array([i for i, _ in rows], np.uint32), flags, lengths.copy(), lengths,
                     data, np.zeros(n, np.uint16), ["can0"], None)


def _one_signal_reference(message: Message, data: bytes) -> dict:
    """cantools' value of each signal decoded on its own (a one-signal message long enough to
    hold it): cantools' own `decode` of these messages fails ("unpacking failed") for
    same-byte-order overlaps and for signals past the message's end."""
    out = {}
    for sig in message.signals:
        if sig.byte_order == "little_endian":
            end_bit = sig.start + sig.length
        else:
            end_bit = 8 * (sig.start // 8) + (7 - sig.start % 8) + sig.length
        single = Message(frame_id=message.frame_id, name="one",
                         length=max(message.length, -(-end_bit // 8)), signals=[sig],
                         strict=True)
        out.update(single.decode(data, decode_choices=False, allow_truncated=True))
    return out


def test_strict_error_names_no_strict_and_lenient_decodes_like_cantools():
    with pytest.raises(RigvalError, match=r"lenient.dbc: invalid DBC: .*--no-strict") as info:
        load_dbc_text(LENIENT_DBC, "lenient.dbc")
    assert "\n" not in str(info.value)
    with pytest.raises(RigvalError) as info:  # not a strictness problem: no hint
        load_dbc_text("BO_ 1 X: 8 A\n SG_ S 0|8@1+\n", "bad.dbc")
    assert "--no-strict" not in str(info.value)
    db = load_dbc_text(LENIENT_DBC, strict=False)
    rng = np.random.default_rng(7)
    rows = [(int(rng.choice([1, 2, 3])), rng.integers(0, 256, int(rng.integers(0, 13)),
                                                       dtype=np.uint8).tobytes())
            for _ in range(600)]
    frames = _frames(rows)
    decoded = decode_frames(frames, db)
    seen: dict[str, int] = {}
    for i, (frame_id, payload) in enumerate(rows):
        message = db.get_message_by_frame_id(frame_id)
        dec = decoded[message.name]
        k = seen[message.name] = seen.get(message.name, -1) + 1
        ours = {name: dec.values[name][k].item() for name in dec.values
                if dec.present[name] is None or dec.present[name][k]}
        assert ours == _one_signal_reference(message, payload), (i, frame_id, payload)
        if message.name == "V":  # no same-order overlap, fits: cantools decodes it whole
            assert ours == message.decode(payload, decode_choices=False, allow_truncated=True)
        lacking = len(ours) < len(message.signals)
        assert bool(dec.truncated is not None and dec.truncated[k]) == lacking, i
    # R and S never fit an 8-byte frame: every X and Y frame of 8 bytes or less is undecodable
    lengths = {name: np.array([len(d) for f, d in rows if db.get_message_by_frame_id(f).name
                               == name]) for name in ("X", "Y", "V")}
    assert count_undecodable(frames, db, decoded) == {
        "X": int(np.count_nonzero(lengths["X"] <= 8)),
        "Y": int(np.count_nonzero(lengths["Y"] <= 8)),
        "V": int(np.count_nonzero(lengths["V"] < 1))}


def test_lenient_dbc_decodes_later_from_the_recording_without_flags(tmp_path, capsys):
    frames = _frames([(1, bytes(range(8 * k, 8 * k + 8))) for k in range(20)]
                     + [(2, bytes(range(12)))])
    out, _ = import_strict_then_lenient(tmp_path, capsys, frames, LENIENT_DBC)
    assert read_bus_config(out)["can0"]["dbc_strict"] == "false"
    db = read_bus_dbcs(out)["can0"]  # loaded as it was at import: no flag needed
    assert [s.name for s in db.get_message_by_name("X").signals] == ["P", "Q", "B", "C", "R"]
    x = decode_recording(out)["X"]
    expected = [_one_signal_reference(db.get_message_by_name("X"), bytes(range(8 * k, 8 * k + 8)))
                for k in range(20)]
    assert x["P"].tolist() == [e["P"] for e in expected]
    assert x["C"].tolist() == [e["C"] for e in expected]
    y = decode_recording(out)["Y"]
    assert y["S"].tolist() == [_one_signal_reference(db.get_message_by_name("Y"),
                                                     bytes(range(12)))["S"]]
    assert read_bus_stats(out)["can0"]["undecodable.X"] == 20  # R never fits 8 bytes
    assert main(["export", str(out), "--signals", "-o", str(tmp_path / "s.csv")]) == 0


def test_rig_profile_strict_false_and_the_bus_metadata(tmp_path):
    from rigval.acquisition.rig_profile import load_profile

    (tmp_path / "lenient.dbc").write_text(LENIENT_DBC)
    profile = tmp_path / "rig.toml"
    profile.write_text('[[bus]]\nname = "pt"\ninterface = "virtual"\nchannel = "c"\n'
                       'dbc = "lenient.dbc"\nstrict = false\n')
    bus = load_profile(profile).buses[0]
    assert bus.strict is False and bus.dbc_texts()[0][0] == "lenient.dbc"
    profile.write_text(profile.read_text().replace("strict = false", "strict = true"))
    with pytest.raises(RigvalError, match="--no-strict"):
        load_profile(profile).buses[0].dbc_texts()
    profile.write_text(profile.read_text().replace("strict = true", 'strict = "no"'))
    with pytest.raises(RigvalError, match=r"bus\[0\]\.strict: expected true or false"):
        load_profile(profile)


def _rig_trace(n: int = 5000, short_0x102: int = 2) -> RawFrames:
    """n frames cycling over rig.dbc's 8-byte standard messages, cantools-encoded; the first
    `short_0x102` frames of MCU_Power (0x102) cut to 4 bytes."""
    db = load_dbc(rig_dbc_path())
    names = ["MCU_Status", "MCU_Power", "MCU_Temps", "TCU_Status", "VCU_Driver"]
    rows = []
    for i in range(n):
        message = db.get_message_by_name(names[i % len(names)])
        values = {s.name: min(s.maximum, s.minimum + (i % 7) * s.scale)
                  for s in message.signals}
        payload = message.encode(values)
        if message.frame_id == 0x102 and i // len(names) < short_0x102:
            payload = payload[:4]
        rows.append((message.frame_id, payload))
    return _frames(rows)


@pytest.mark.parametrize("key", ["log", "asc"])
@pytest.mark.parametrize("decode", [True, False])
def test_trace_with_short_frames_imports_every_frame(tmp_path, capsys, key, decode):
    trace = _rig_trace()
    path = tmp_path / f"trace.{key}"
    write_frames(path, trace, key)
    out = tmp_path / "x.mcap"
    argv = ["import", str(path), "-o", str(out)] + ([] if decode else ["--no-decode"])
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "can0: 2 frames do not fit their DBC message (2 MCU_Power)" in err
    raw = read_raw(out)
    assert len(raw) == 5000
    np.testing.assert_array_equal(raw.length, trace.length)
    np.testing.assert_array_equal(raw.data[:, :8], trace.data[:, :8])
    info = summarize(out)
    assert info["buses"]["can0"]["undecodable"] == {"MCU_Power": 2}
    assert "2 frames do not fit their DBC message (2 MCU_Power)" in format_summary(info)
    assert read_bus_config(out)["can0"]["decoded"] == str(decode).lower()
    if decode:  # the short frames keep what fits (DcVoltage, DcCurrent: bytes 0-3)
        assert info["decoded_channels"]["/can/can0/MCU_Power"]["messages"] == 1000
    power = decode_recording(out)["MCU_Power"]
    assert len(power) == 1000
    assert power["DcPower"].isna().sum() == 2 and power["DcVoltage"].notna().all()
    warnings: list[str] = []
    read_rig_signals(out, warnings)  # the analysis report's warnings
    assert any(w.startswith("can0: 2 frames do not fit their DBC message (2 MCU_Power)")
               for w in warnings), warnings


def test_dbc_none_imports_raw_only(tmp_path, capsys):
    path = tmp_path / "trace.log"
    write_frames(path, _rig_trace(50, 0), "log")
    out = tmp_path / "x.mcap"
    assert main(["import", str(path), "--dbc", "none", "-o", str(out)]) == 0
    assert "warning" not in capsys.readouterr().err
    assert len(read_raw(out)) == 50 and read_attachments(out) == {}
    assert read_bus_config(out)["can0"] == {"interface": "import (log)", "channel": "trace.log",
                                            "dbc": "", "decoded": "false"}
    assert main(["import", str(path), "--dbc", "none", "--dbc", "rig", "-o", str(out)]) == 2


@pytest.mark.parametrize("decode", [True, False])
def test_writer_counts_frames_that_do_not_fit_their_message(tmp_path, decode):
    """Too short for a signal of their multiplexer page, or the message's ID in the other
    (standard/extended) format; a short frame whose page is complete is not counted; the
    same counts with and without the decoded layer."""
    db = load_dbc(rig_dbc_path())
    energy = db.get_message_by_name("VCU_Energy")  # EnergyMux byte 0; m0 ends byte 5
    m0 = energy.encode({"EnergyMux": 0, "Soc": 50, "BatteryTemp": 20, "RangeEstimate": 100})
    m1 = energy.encode({"EnergyMux": 1, "DistanceDriven": 12.5, "EnergyUsed": 1.5})
    rows = [(0x311, m0[:3]), (0x311, m1[:5]), (0x311, m0[:6]), (0x311, m0), (0x311, b""),
            (0x101, bytes(8)), (0x101, bytes(8)), (0x101, bytes(8)), (0x7F0, bytes(2))]
    frames = _frames(rows, extended={5, 6, 7})  # 0x101 as an extended ID: not MCU_Status
    out = tmp_path / "w.mcap"
    with RecordingWriter(out) as writer:
        writer.add_bus("can0", dbcs=[("rig.dbc", rig_dbc_path().read_text())], decode=decode)
        writer.write_bus_frames("can0", frames)
        assert writer.undecodable_frames("can0") == {"VCU_Energy": 3, "MCU_Status": 3}
    stats = read_bus_stats(out)["can0"]
    assert (stats["undecodable_frames"], stats["undecodable.VCU_Energy"],
            stats["undecodable.MCU_Status"]) == (6, 3, 3)
    assert len(read_raw(out)) == len(rows)
    dec = decode_recording(out)["VCU_Energy"]
    assert dec["Soc"].notna().tolist() == [True, False, True, True, False]
    assert dec["BatteryTemp"].notna().tolist() == [False, False, True, True, False]
    assert dec["DistanceDriven"].notna().tolist() == [False, True, False, False, False]


def test_logging_session_runs_on_through_stray_frames(tmp_path, capsys):
    """`rigval log` on a virtual bus that also carries short MCU_Power frames and unknown
    IDs: the session runs its duration, keeps every frame and stores the counts."""
    channel = f"stray-{time.time_ns()}"
    out = tmp_path / "log.mcap"
    sent = []

    def sender():
        deadline = time.monotonic() + 60
        while not out.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        with can.Bus(interface="virtual", channel=channel) as bus:
            for i in range(300):
                msg = (can.Message(arbitration_id=0x102, data=bytes(3), is_extended_id=False)
                       if i % 50 == 0 else
                       can.Message(arbitration_id=0x7E5 if i % 3 else 0x101, data=bytes(8),
                                   is_extended_id=False))
                bus.send(msg)
                sent.append(msg)

    thread = threading.Thread(target=sender)
    thread.start()
    try:
        code = main(["log", "--interface", "virtual", "--channel", channel, "--dbc", "rig",
                     "--out", str(out), "--duration", "2", "--quiet"])
    finally:
        thread.join()
    assert code == 0, capsys.readouterr().err
    assert len(read_raw(out)) == len(sent) == 300
    stats = read_bus_stats(out)[channel]
    assert stats["undecodable.MCU_Power"] == 6 and stats["undecodable_frames"] == 6
