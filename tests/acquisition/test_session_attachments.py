"""The session's own files (cycle, vehicle, schedule) as attachments: names, media types,
bit-exact round trip, and a named but missing attachment as one line."""

import pytest

from rigval.acquisition.dbc import rig_dbc_path
from rigval.acquisition.recording_format import (
    SESSION_FILE_MEDIA_TYPES,
    attached_session_files,
    attachment_kind,
)
from rigval.acquisition.recording_reader import read_attachments, read_metadata, scan
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.base.errors import RigvalError


def test_session_files_round_trip_with_unique_names(tmp_path):
    path = tmp_path / "s.mcap"
    files = {"cycle": ("/abs/dir/a.csv", b"time_s,speed_kmh\n0,0\n1,\xc3\xa9\n"),
             "schedule": ("other/a.csv", b"from_gear,line,speed,throttle\n"),
             "vehicle": ("rig.dbc", b"[vehicle]\n")}  # clashes with the DBC's name
    with RecordingWriter(path) as w:
        w.add_session_metadata({"cycle": "/abs/dir/a.csv", "operator": "me"}, files)
        w.add_bus("rig", dbcs=[("rig.dbc", rig_dbc_path().read_text())])
    session = read_metadata(path)["session"]
    assert session["operator"] == "me"
    assert (session["cycle"], session["cycle_attachment"]) == ("a.csv", "a.csv")
    assert (session["schedule"], session["schedule_attachment"]) == ("a.csv", "a-2.csv")
    assert session["vehicle_attachment"] == "rig.dbc"
    assert read_metadata(path)["bus.rig"]["dbc"] == "rig-2.dbc"  # the DBC steps aside
    kinds = {a.name: attachment_kind(a.media_type) for a in scan(path).attachments}
    assert kinds == {"a.csv": "cycle", "a-2.csv": "schedule", "rig.dbc": "vehicle",
                     "rig-2.dbc": "dbc"}
    assert {a.media_type for a in scan(path).attachments} >= set(
        SESSION_FILE_MEDIA_TYPES[k] for k in files)
    back = attached_session_files(session, read_attachments(path))
    assert back == {kind: (name.rsplit("/", 1)[-1], data)
                    for kind, (name, data) in files.items()}


def test_the_same_file_twice_is_attached_once(tmp_path):
    path = tmp_path / "s.mcap"
    data = b"name = 'x'\n"
    with RecordingWriter(path) as w:
        assert w.attach_file("x/s.toml", data, "rigval/schedule") == "s.toml"
        assert w.attach_file("y/s.toml", data, "rigval/schedule") == "s.toml"
        assert w.attach_file("y/s.toml", data, "rigval/vehicle") == "s-2.toml"
    assert [a.name for a in scan(path).attachments] == ["s.toml", "s-2.toml"]


def test_a_missing_session_attachment_is_one_line():
    with pytest.raises(RigvalError, match=r"^rec\.mcap: cycle attachment 'c\.csv' is missing$"):
        attached_session_files({"cycle": "c.csv", "cycle_attachment": "c.csv"}, {},
                               "rec.mcap")
