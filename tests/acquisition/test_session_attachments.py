"""The one attachment mechanism: the session's own files (signal map, cycle, vehicle,
schedule) and the DBCs attached by kind - names, media types, bit-exact round trip - and
the one UTF-8 policy: a missing or non-UTF-8 attachment is one line, on writing as on
reading."""

import pytest

from rigval.acquisition.attachments import (
    MEDIA_TYPES,
    attached_text,
    attachment_kind,
    bus_dbcs,
    session_attachments,
)
from rigval.acquisition.dbc import rig_dbc_path
from rigval.acquisition.recording_reader import read_attachments, read_metadata, scan
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.acquisition.signal_map import attached_signal_map, parse_signal_map, signal_map_files
from rigval.base.errors import RigvalError

SIGNAL_MAP = '[signals]\nmotor_speed_rpm = "MCU_Status.MotorSpeed"\n'


def test_session_files_round_trip_with_unique_names(tmp_path):
    path = tmp_path / "s.mcap"
    files = {"cycle": ("/abs/dir/a.csv", b"time_s,speed_kmh\n0,0\n1,\xc3\xa9\n"),
             "schedule": ("other/a.csv", b"from_gear,line,speed,throttle\n"),
             "vehicle": ("rig.dbc", b"[vehicle]\n"),  # clashes with the DBC's name
             **signal_map_files(parse_signal_map(SIGNAL_MAP, "m.toml"))}
    with RecordingWriter(path) as w:
        w.add_session_metadata({"cycle": "/abs/dir/a.csv", "operator": "me"}, files)
        w.add_bus("rig", dbcs=[("rig.dbc", rig_dbc_path().read_text())])
    session = read_metadata(path)["session"]
    assert session["operator"] == "me"
    assert (session["cycle"], session["cycle_attachment"]) == ("a.csv", "a.csv")
    assert (session["schedule"], session["schedule_attachment"]) == ("a.csv", "a-2.csv")
    assert session["vehicle_attachment"] == "rig.dbc"
    assert session["signal_map_attachment"] == "signal-map.toml"
    assert read_metadata(path)["bus.rig"]["dbc"] == "rig-2.dbc"  # the DBC steps aside
    index = scan(path)
    kinds = {a.name: attachment_kind(a.media_type) for a in index.attachments}
    assert kinds == {"a.csv": "cycle", "a-2.csv": "schedule", "rig.dbc": "vehicle",
                     "signal-map.toml": "signal_map", "rig-2.dbc": "dbc"}
    assert {a.media_type for a in index.attachments} == {MEDIA_TYPES[k] for k in kinds.values()}
    back = session_attachments(index)
    assert back == {kind: (name.rsplit("/", 1)[-1], data.decode())
                    for kind, (name, data) in files.items()}
    assert attached_text(index, "dbc", "rig-2.dbc") == rig_dbc_path().read_text()
    assert set(bus_dbcs(index)) == {"rig"}
    assert attached_signal_map(index).text == SIGNAL_MAP


def test_the_same_file_twice_is_attached_once(tmp_path):
    path = tmp_path / "s.mcap"
    data = b"name = 'x'\n"
    with RecordingWriter(path) as w:
        assert w.attach_file("x/s.toml", data, "rigval/schedule") == "s.toml"
        assert w.attach_file("y/s.toml", data, "rigval/schedule") == "s.toml"
        assert w.attach_file("y/s.toml", data, "rigval/vehicle") == "s-2.toml"
    assert [a.name for a in scan(path).attachments] == ["s.toml", "s-2.toml"]


def test_a_missing_session_attachment_is_one_line(tmp_path):
    path = tmp_path / "rec.mcap"
    with RecordingWriter(path) as w:
        w.add_metadata("session", {"cycle": "c.csv", "cycle_attachment": "c.csv"})
    with pytest.raises(RigvalError, match=r"rec\.mcap: cycle attachment 'c\.csv' is missing$"):
        session_attachments(scan(path))


def test_a_file_not_utf8_is_refused_on_writing(tmp_path):
    with RecordingWriter(tmp_path / "rec.mcap") as w, pytest.raises(
            RigvalError, match=r"^dir/c\.csv: cycle file is not UTF-8 text$"):
        w.add_session_metadata({}, {"cycle": ("dir/c.csv", b"time_s\n\xe9\n")})


@pytest.mark.parametrize("kind, name, media_type", [
    ("cycle", "c.csv", "rigval/cycle"), ("signal_map", "signal-map.toml", "application/toml"),
    ("dbc", "rig.dbc", "application/x-dbc")])
def test_an_attachment_not_utf8_is_one_line_naming_file_and_attachment(
        tmp_path, kind, name, media_type):
    """Written by another tool (the writer refuses it): every kind reads by one rule."""
    path = tmp_path / "rec.mcap"
    with RecordingWriter(path) as w:
        w.add_metadata("session", {f"{kind}_attachment": name})
        w.add_metadata("bus.can0", {"dbc": name if kind == "dbc" else ""})
        w.add_attachment(name, b"\xff\xfe not text", media_type)
    label = {"dbc": "DBC", "signal_map": "signal map", "cycle": "cycle"}[kind]
    want = rf"rec\.mcap: {label} attachment '{name}' is not UTF-8 text$"
    with pytest.raises(RigvalError, match=want):
        if kind == "dbc":
            bus_dbcs(scan(path))
        elif kind == "signal_map":
            attached_signal_map(scan(path))
        else:
            session_attachments(scan(path))


def test_a_previous_format_signal_map_is_found_by_its_name(tmp_path):
    """Before the signal map was a session file, it was attached as `signal-map.toml` and no
    record named it."""
    path = tmp_path / "old.mcap"
    with RecordingWriter(path) as w:
        w.add_attachment("signal-map.toml", SIGNAL_MAP.encode(), "application/toml")
    index = scan(path)
    assert session_attachments(index) == {"signal_map": ("signal-map.toml", SIGNAL_MAP)}
    assert attached_signal_map(index).text == SIGNAL_MAP
    assert read_attachments(path) == {"signal-map.toml": SIGNAL_MAP.encode()}
