"""Self-describing sessions: a recording made with a user's cycle, vehicle (with its motor
map) and schedule files carries them, and analyses the same once the originals are gone."""

import hashlib
import json
import shutil
from pathlib import Path

import pytest

from rigval.acquisition.recording_reader import read_attachments, read_metadata
from rigval.analysis.batch import process_recording
from rigval.analysis.pipeline import analyze_recording, json_safe
from rigval.analysis.reports import load_criteria
from rigval.cli.main import main
from rigval.sims.cycles import read_cycle_csv
from rigval.sims.shift_schedule import general_schedule, load_schedule, save_schedule
from rigval.sims.simulate import simulate
from rigval.sims.vehicle import DEFAULT_VEHICLE, load_vehicle
from tests.analysis.vehicle_file import vehicle_file

CYCLE_CSV = "time_s,speed_kmh\n0,0\n4,15\n14,38\n30,38\n42,0\n50,0\n"
FIGURES = ("signals", "energy", "range_km", "range_energy_km", "soc_end_pct", "j2951",
           "distance_km", "shifts", "operating_points")


def _inputs(folder: Path) -> dict[str, Path]:
    """A short cycle CSV, a heavier C70GB on its table motor map (in a subfolder, referenced
    relatively) and a general schedule with an earlier up-shift, as TOML."""
    folder.mkdir()
    (folder / "maps").mkdir()
    shutil.copy(DEFAULT_VEHICLE.with_name("c70gb_motor_map.csv"), folder / "maps" / "van_map.csv")
    vehicle = vehicle_file(folder, "van.toml", mass_kg="2100.0", model='"table"',
                           table='"maps/van_map.csv"')
    cycle = folder / "short.csv"
    cycle.write_text(CYCLE_CSV)
    schedule = folder / "early.toml"
    save_schedule(general_schedule(load_vehicle(vehicle), upshift_kmh=25.0), schedule)
    return {"cycle": cycle, "vehicle": vehicle, "schedule": schedule,
            "motor_map": folder / "maps" / "van_map.csv"}


def _figures(result) -> str:
    return json.dumps(json_safe({k: result.report.get(k) for k in FIGURES}), sort_keys=True)


def _reference(recording: Path, vehicle, cycle, schedule, vehicle_file_) -> str:
    """The analysis against a simulation of the given objects (what --sim auto must match)."""
    soc0 = float(read_metadata(recording)["session"]["soc0_pct"])
    sim = simulate(vehicle, cycle, schedule, dt_s=0.01, output_dt_s=0.1, soc0_pct=soc0).frame
    return _figures(analyze_recording(recording, sim=sim, vehicle=vehicle_file_))


@pytest.fixture(scope="module")
def moved(tmp_path_factory):
    """A virtual-rig recording of the user's files, then the files deleted and the recording
    moved; with the reference figures computed while the files were there."""
    base = tmp_path_factory.mktemp("session")
    files = _inputs(base / "inputs")
    originals = {kind: path.read_bytes() for kind, path in files.items()}
    recording = base / "rec.mcap"
    assert main(["rig", "--cycle", str(files["cycle"]), "--vehicle", str(files["vehicle"]),
                 "--schedule", str(files["schedule"]), "--out", str(recording),
                 "--quiet"]) == 0
    objects = (load_vehicle(files["vehicle"]), read_cycle_csv(files["cycle"]),
               load_schedule(files["schedule"]))
    reference = _reference(recording, *objects, files["vehicle"])
    default = load_vehicle(None)
    explicit = _reference(recording, default, objects[1], load_schedule(files["schedule"]),
                          DEFAULT_VEHICLE)
    shutil.rmtree(base / "inputs")
    (base / "elsewhere").mkdir()
    target = base / "elsewhere" / "rec.mcap"
    recording.rename(target)
    return {"recording": target, "originals": originals, "reference": reference,
            "explicit": explicit, "cwd": base}


def test_metadata_keeps_file_names_and_attachment_names(moved):
    session = read_metadata(moved["recording"])["session"]
    attachments = read_attachments(moved["recording"])
    assert (session["cycle"], session["vehicle"], session["schedule"]) == (
        "short.csv", "van.toml", "early.toml")
    assert session["motor_map"] == "van_map.csv"
    for kind, data in moved["originals"].items():
        assert attachments[session[f"{kind}_attachment"]] == data  # bit-exact
    assert not any("/" in v for k, v in session.items() if k.startswith(tuple(
        moved["originals"])))


def test_auto_simulation_uses_the_attachments_on_any_machine(moved, monkeypatch):
    monkeypatch.chdir(moved["cwd"])
    result = analyze_recording(moved["recording"])
    assert result.report["sim_source"] == "auto"
    assert result.report["signals"]  # the simulation ran
    assert _figures(result) == moved["reference"]


def test_an_explicit_vehicle_wins_over_the_attached_one(moved, monkeypatch):
    monkeypatch.chdir(moved["cwd"])
    result = analyze_recording(moved["recording"], vehicle=DEFAULT_VEHICLE)
    assert _figures(result) == moved["explicit"]
    assert moved["explicit"] != moved["reference"]  # the vehicle matters to these figures


def test_info_lists_the_attachments(moved, capsys):
    assert main(["info", str(moved["recording"])]) == 0
    out = capsys.readouterr().out
    names = {"cycle": "short.csv", "vehicle": "van.toml", "schedule": "early.toml",
             "motor_map": "van_map.csv"}
    for kind, data in moved["originals"].items():
        digest = hashlib.sha256(data).hexdigest()[:12]
        assert f"    {names[kind]}: {kind}, {len(data)} bytes, sha256 {digest}" in out
    assert "    rig.dbc: dbc, " in out


def test_a_batch_worker_needs_no_input_files(moved, monkeypatch, tmp_path):
    """What a worker of an external cluster does: analyse from its own cwd, no files."""
    monkeypatch.chdir(tmp_path)
    outcome = process_recording(moved["recording"], "rec", tmp_path / "out", load_criteria(None))
    assert outcome.error is None and outcome.row["status"] != "ERROR"
    assert outcome.row["cycle"] == "short.csv"
    report = json.loads((tmp_path / "out" / "rec" / "report.json").read_text())
    assert report["sim_source"] == "auto" and report["signals"]


def test_import_attaches_the_files_given(moved, tmp_path):
    inputs = _inputs(tmp_path / "inputs")
    log = tmp_path / "rec.log"
    assert main(["export", str(moved["recording"]), "--to", "log", "-o", str(log)]) == 0
    out = tmp_path / "imported.mcap"
    assert main(["import", str(log), "--bus", "rig", "-o", str(out), "--cycle",
                 str(inputs["cycle"]), "--vehicle", str(inputs["vehicle"]),
                 "--schedule", "general"]) == 0
    session = read_metadata(out)["session"]
    attachments = read_attachments(out)
    assert session["schedule"] == "general" and "schedule_attachment" not in session
    for kind in ("cycle", "vehicle", "motor_map"):
        assert attachments[session[f"{kind}_attachment"]] == inputs[kind].read_bytes()


def test_log_attaches_option_and_meta_files_to_every_rotated_file(tmp_path):
    inputs = _inputs(tmp_path / "inputs")
    sched_csv = tmp_path / "inputs" / "early.csv"
    save_schedule(load_schedule(inputs["schedule"]), sched_csv)
    out = tmp_path / "log.mcap"
    assert main(["log", "--interface", "virtual", "--channel", "rigval-attach-test",
                 "--out", str(out), "--duration", "0.6", "--rotate-s", "0.25", "--quiet",
                 "--vehicle", str(inputs["vehicle"]), "--schedule", str(sched_csv),
                 "--meta", f"cycle={inputs['cycle']}"]) == 0
    files = sorted(tmp_path.glob("log-*.mcap"))
    assert len(files) >= 2
    for path in files:
        session = read_metadata(path)["session"]
        attachments = read_attachments(path)
        assert (session["cycle"], session["schedule"]) == ("short.csv", "early.csv")
        assert attachments[session["cycle_attachment"]] == inputs["cycle"].read_bytes()
        assert attachments[session["schedule_attachment"]] == sched_csv.read_bytes()
        assert attachments[session["motor_map_attachment"]] == inputs["motor_map"].read_bytes()


@pytest.mark.parametrize("argv, message", [
    (["--cycle", "missing.csv"], "cycle CSV not found: missing.csv"),
    (["--meta", "vehicle=missing.toml"], "vehicle file not found: missing.toml"),
])
def test_log_with_a_missing_input_file_is_one_line_exit_2(tmp_path, capsys, argv, message):
    code = main(["log", "--interface", "virtual", "--channel", "rigval-attach-bad",
                 "--out", str(tmp_path / "x.mcap"), "--duration", "0.1", "--quiet", *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and "\n" not in err
    assert not list(tmp_path.iterdir())


def test_a_range_test_on_an_attached_user_cycle_splits_into_its_repetitions(tmp_path,
                                                                              monkeypatch):
    """The attached cycle is the repetitions' template, so a moved recording still splits."""
    cycle = tmp_path / "hill.csv"
    cycle.write_text("time_s,speed_kmh\n0,0\n20,40\n60,40\n80,0\n100,0\n", encoding="utf-8")
    rec = tmp_path / "rec.mcap"
    assert main(["rig", "--cycle", str(cycle), "--repeat", "3", "--out", str(rec),
                 "--quiet"]) == 0
    cycle.unlink()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    result = analyze_recording(rec)
    assert [s["repetition"] for s in result.report["segments"]] == [1, 2, 3]
    assert not any("repetitions not looked for" in w for w in result.warnings)
