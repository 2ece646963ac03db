"""Sessions of several files: the virtual rig rotated into segments on two buses, read back
as one session (order, continuity, gaps), and info/export/batch on a session directory."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from rigval.acquisition.recording_reader import read_metadata, read_raw
from rigval.acquisition.session_files import group_sessions, open_session
from rigval.acquisition.virtual_rig import TWO_BUSES, RigConfig, build_run, record_rotated
from rigval.analysis.batch import expand_paths, session_names
from rigval.base.errors import RigvalError
from rigval.cli.main import main

SESSION = Path(__file__).resolve().parents[2] / "recordings" / "ece3-pt-dyno"
NAMES = [f"rigval-20260101T100000Z-{k:04d}.mcap" for k in range(1, 5)]


@pytest.fixture(scope="module")
def short_run():
    return build_run("nedc", "economic", None, RigConfig(message_buses=dict(TWO_BUSES)),
                     duration_s=30.0)


def test_rotated_segments_chain_and_continue_sequences(tmp_path, short_run):
    files = record_rotated(tmp_path / "s", short_run, 10.0)
    assert [f.name for f in files] == NAMES[:3]
    metas = [read_metadata(f)["session"] for f in files]
    assert [m["segment"] for m in metas] == ["1", "2", "3"]
    assert [m.get("previous_file") for m in metas] == [None, NAMES[0], NAMES[1]]
    assert len({m["session_id"] for m in metas}) == 1
    session = open_session([tmp_path / "s"])
    assert session.paths == files and session.buses() == ["pt", "dyno"]
    blocks = list(session.iter_blocks("dyno"))
    first = np.array([b.first_sequence for b in blocks])
    sizes = np.array([b.length.size for b in blocks])
    assert np.array_equal(first[1:], (first + sizes)[:-1])  # no gap, no overlap at boundaries
    whole = short_run.traffic.frames
    parts = list(session.iter_frames())
    assert sum(len(p) for p in parts) == len(whole)
    joined = np.concatenate([p.timestamp_ns for p in parts])
    assert np.array_equal(np.sort(joined), whole.timestamp_ns)
    # every message on its bus: dyno carries DYNO_Shaft and PSU_Status (and error frames)
    dyno = read_raw(files[0], "dyno")
    data_ids = set(dyno.arbitration_id[(dyno.flags & 0x04) == 0].tolist())
    assert data_ids == {0x18FF1410, 0x400}  # DYNO_Shaft (extended), PSU_Status


def test_missing_middle_segment_is_one_line_naming_the_file(tmp_path, capsys):
    gap = tmp_path / "gap"
    shutil.copytree(SESSION, gap)
    (gap / NAMES[1]).unlink()
    with pytest.raises(RigvalError, match=NAMES[1]) as err:
        open_session([gap])
    assert "\n" not in str(err.value)
    assert main(["analyze", str(gap), "--sim", "none", "--out", str(tmp_path / "o")]) == 2
    assert NAMES[1] in capsys.readouterr().err
    session = open_session([gap], allow_gaps=True)
    assert session.missing == [NAMES[1]] and len(session.paths) == 3
    (gap / NAMES[0]).unlink()  # the first one missing too: named from the renumbered pattern
    assert open_session([gap], allow_gaps=True).missing == NAMES[:2]


def test_allow_gaps_puts_the_gap_in_the_report_warnings(tmp_path):
    from rigval.analysis.pipeline import analyze_recording

    gap = tmp_path / "gap"
    shutil.copytree(SESSION, gap)
    (gap / NAMES[2]).unlink()
    result = analyze_recording([gap], sim=None, allow_gaps=True)
    assert any(NAMES[2] in w for w in result.report["warnings"])
    assert result.report["recording"]["missing_files"] == [NAMES[2]]
    assert any("gap(s) in the rig signals" in w for w in result.report["warnings"])


def test_info_and_export_on_the_session_directory(tmp_path, capsys):
    assert main(["info", str(SESSION), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert [Path(f).name for f in info["files"]] == NAMES and info["missing_files"] == []
    frames = [read_raw(SESSION / n) for n in NAMES]
    per_bus = {b: sum(int(np.count_nonzero(f.bus == f.bus_names.index(b))) for f in frames)
               for b in ("pt", "dyno")}
    assert {b: t["frames"] for b, t in info["buses"].items()} == per_bus
    assert info["duration_s"] == pytest.approx(590.0, abs=0.01)
    out = tmp_path / "all.log"
    assert main(["export", str(SESSION), "--to", "log", "-o", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert len(lines) == sum(per_bus.values())
    stamps = np.array([float(line.split()[0].strip("()")) for line in lines])
    assert np.all(np.diff(stamps) >= 0)  # segments follow each other in time


def test_batch_groups_a_session_directory(tmp_path):
    shutil.copytree(SESSION, tmp_path / "in" / "session")
    shutil.copy(SESSION.parent / "nedc-economic.mcap", tmp_path / "in")
    found = expand_paths([tmp_path / "in"])
    assert found == [tmp_path / "in" / "nedc-economic.mcap",
                     tuple((tmp_path / "in" / "session" / n) for n in NAMES)]
    assert session_names(found) == ["nedc-economic", "rigval-20260101T100000Z"]
    assert len(group_sessions([tmp_path / "in"])) == 2
    with pytest.raises(RigvalError, match="2 sessions"):
        open_session([tmp_path / "in"])


@pytest.mark.slow
def test_session_gives_the_figures_of_the_unsplit_recording(tmp_path):
    """The rotated two-bus fixture and the same run in one file, on two buses and on one:
    report.json equal (the same frames, blocks and time base), apart from file facts."""
    from dataclasses import replace

    from rigval.acquisition.virtual_rig import record_direct
    from rigval.analysis.pipeline import analyze_recording, json_safe
    from tests.acquisition.test_fixtures_virtual_rig import _make_fixtures_module

    run = _make_fixtures_module().session_run("ece3-pt-dyno")
    one_bus = build_run("nedc", "economic", None, replace(run.config, message_buses={}),
                        duration_s=590.0)
    reports = [analyze_recording(p).report for p in (
        [SESSION], record_direct(tmp_path / "two.mcap", run, decode=False),
        record_direct(tmp_path / "one.mcap", one_bus, decode=False))]

    def figures(report):  # the signal sources name the bus; every other figure is the same
        sources = {name: {k: v for k, v in src.items() if k != "bus"}
                   for name, src in report["signal_sources"].items()}
        out = json_safe({k: v for k, v in report.items()
                         if k not in ("recording", "metadata", "signal_sources")})
        return json.dumps({**out, "sources": sources}, sort_keys=True)

    assert reports[0]["recording"]["buses"] == ["pt", "dyno"]
    assert reports[0]["signal_sources"]["halfshaft_torque_nm"]["bus"] == "dyno"
    assert reports[2]["signal_sources"]["halfshaft_torque_nm"]["bus"] == "rig"
    assert reports[0]["range_km"] > 0 and reports[0]["signals"]
    assert figures(reports[0]) == figures(reports[1]) == figures(reports[2])
