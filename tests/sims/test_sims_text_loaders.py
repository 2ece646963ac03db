"""Loading from text (a recording's attachment) goes through the file loaders: the same
objects as from the files, the same one-line errors naming the file."""

import dataclasses as dc
import shutil

import numpy as np
import pytest

from rigval.base.errors import RigvalError
from rigval.sims.cycles import read_cycle_csv
from rigval.sims.input_files import input_files, names_file
from rigval.sims.motor import efficiency_map, load_motor_map
from rigval.sims.shift_schedule import general_schedule, load_schedule, save_schedule
from rigval.sims.vehicle import DEFAULT_VEHICLE, load_vehicle

MAP = DEFAULT_VEHICLE.with_name("c70gb_motor_map.csv")


def test_cycle_from_text_equals_the_file(tmp_path):
    path = tmp_path / "c.csv"
    path.write_text("time_s,speed_kmh,grade_pct\n0,0,0\n10,36,1.5\n20,0,0\n")
    a, b = read_cycle_csv(path), read_cycle_csv("c.csv", path.read_text())
    assert b.name == a.name == "c"
    for field in ("time_s", "speed_mps", "grade_pct"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    with pytest.raises(RigvalError, match=r"^c\.csv: line 3, column time_s: time 0 not"):
        read_cycle_csv("c.csv", "time_s,speed_kmh\n0,0\n0,10\n")


@pytest.mark.parametrize("suffix", [".toml", ".csv"])
def test_schedule_from_text_equals_the_file(tmp_path, suffix):
    path = tmp_path / f"s{suffix}"
    save_schedule(general_schedule(load_vehicle(None), upshift_kmh=30.0), path)
    assert load_schedule(f"s{suffix}", path.read_text()) == load_schedule(path)
    with pytest.raises(RigvalError, match=rf"^s{suffix}: "):
        load_schedule(f"s{suffix}", "from_gear,line\n" if suffix == ".csv" else "name = [")


def test_vehicle_from_text_carries_its_motor_map(tmp_path):
    text = DEFAULT_VEHICLE.read_text().replace('model = "parametric"', 'model = "table"', 1)
    path = tmp_path / "t.toml"
    path.write_text(text)
    shutil.copy(MAP, tmp_path / "c70gb_motor_map.csv")
    from_file = efficiency_map(load_vehicle(path).motor)
    from_text = load_vehicle("t.toml", text, MAP.read_text())
    got = efficiency_map(from_text.motor)
    np.testing.assert_array_equal(got.efficiency, from_file.efficiency)
    np.testing.assert_array_equal(got.speed_rpm, load_motor_map(MAP).speed_rpm)
    assert dc.replace(from_text, path=path.resolve(), motor=load_vehicle(path).motor) == \
        load_vehicle(path)
    with pytest.raises(RigvalError, match="motor.efficiency.table: no such file"):
        load_vehicle(tmp_path / "elsewhere" / "t.toml", text)  # a table model needs its map


def test_input_files_reads_and_checks_only_files(tmp_path):
    (tmp_path / "c.csv").write_text("time_s,speed_kmh\n0,0\n5,10\n")
    vehicle = tmp_path / "v.toml"
    shutil.copy(DEFAULT_VEHICLE, vehicle)
    shutil.copy(MAP, tmp_path / "c70gb_motor_map.csv")
    files = input_files({"cycle": str(tmp_path / "c.csv"), "vehicle": vehicle,
                         "schedule": "economic", "notes": "x.csv"})
    assert files == {"cycle": ("c.csv", (tmp_path / "c.csv").read_bytes()),
                     "vehicle": ("v.toml", vehicle.read_bytes()),
                     "motor_map": ("c70gb_motor_map.csv", MAP.read_bytes())}
    assert not names_file("cycle", "nedc") and not names_file("cycle", "WLTC 3.2")
    assert names_file("schedule", "s.CSV") and not names_file("vehicle", "v.csv")
    (tmp_path / "bad.csv").write_text("time_s\n0\n")
    with pytest.raises(RigvalError, match="bad.csv: missing column speed_kmh"):
        input_files({"cycle": str(tmp_path / "bad.csv")})
