"""Computed schedules as data (save/load round trips, bad files), `rigval schedule`, PNG plots."""

import json
from pathlib import Path

import numpy as np
import pytest

from rigval.base.errors import RigvalError
from rigval.cli.main import main
from rigval.cli.schedule import KINDS
from rigval.sims import shift_schedule as ss
from rigval.sims.dynamic_schedule import dynamic_schedule
from rigval.sims.economic_schedule import economic_schedule
from rigval.sims.schedule_plots import (
    plot_acceleration_curves,
    plot_efficiency_along_torque,
    plot_efficiency_map,
    plot_schedule,
)
from rigval.sims.vehicle import load_vehicle

VEH = load_vehicle()
ECO = economic_schedule(VEH)
DYN = dynamic_schedule(VEH)


@pytest.mark.parametrize("suffix", [".toml", ".csv"])
@pytest.mark.parametrize("schedule", [DYN, ECO], ids=["dynamic", "economic"])
def test_round_trip_is_bit_exact(tmp_path, schedule, suffix):
    path = tmp_path / f"s{suffix}"
    ss.save_schedule(schedule, path)
    back = ss.load_schedule(path)
    assert back.upshift == schedule.upshift and back.downshift == schedule.downshift
    if suffix == ".toml":
        assert back.name == schedule.name and back.kind == schedule.kind
        assert back.params["no_crossing"] == schedule.params["no_crossing"]
    assert ss.resolve_schedule(path, VEH).upshift == schedule.upshift


def test_registered_names_resolve():
    assert ss.resolve_schedule("dynamic", VEH).upshift == DYN.upshift
    assert ss.resolve_schedule("economic", VEH).downshift == ECO.downshift


@pytest.mark.parametrize("text, match", [
    ('name = "x"\nkind = "k"\n[[pair]]\nfrom_gear = 1\nup = [[30, 0.0], [60, 1.0]]\n'
     'down = [[40, 0.0], [70, 1.0]]\n', "shift hunting"),
    ('name = "x"\nkind = "k"\n[[pair]]\nfrom_gear = 1\nup = [[30, 0.0], [60, 1.5]]\n'
     'down = [[20, 0.0], [50, 1.0]]\n', "throttle 1.5 outside"),
    ('name = "x"\n[[pair]]\nfrom_gear = 1\nup = [[30, 0.0]]\ndown = [[20, 0.0]]\n', "missing key kind"),
    ('name = "x"\nkind = "k"\npair = [\n', "not valid TOML"),
])
def test_bad_toml_schedule_files_raise(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(RigvalError, match=match):
        ss.load_schedule(path)


def test_bad_csv_schedule_file_names_the_line(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("from_gear,line,speed_kmh,throttle\n1,up,30,0\n1,up,fast,1\n1,down,20,0\n")
    with pytest.raises(RigvalError, match="line 3"):
        ss.load_schedule(path)


def test_three_pair_schedule_for_a_two_gear_car_is_rejected(tmp_path):
    three = ss.speed_only_schedule([30.0, 60.0], [20.0, 45.0], "three")
    path = tmp_path / "three.toml"
    ss.save_schedule(three, path)
    want = (r"'three' \(lines for 3 gears\) needs a vehicle with 3 gears; "
            r"vehicle 'c70gb' \(c70gb.toml\) has 2 gears$")
    with pytest.raises(RigvalError, match=want):
        ss.resolve_schedule(path, VEH)


def test_cli_schedule_writes_file_and_plot(tmp_path, capsys):
    out, png = tmp_path / "eco.toml", tmp_path / "eco.png"
    assert main(["schedule", "--kind", "economic", "--out", str(out), "--plot", str(png)]) == 0
    assert ss.load_schedule(out).upshift == ECO.upshift
    assert png.stat().st_size > 10_000
    text = capsys.readouterr().out
    assert "no point at output_torque_nm" in text and "gears 1-2 up" in text
    assert main(["schedule", "--kind", "dynamic", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["kind"] == "dynamic" and doc["pair"][0]["up"][0][1] == 1.0


def test_cli_schedule_kinds_are_the_registry_names(capsys):
    """`--kind` lists the registry's names (general, and each sims/N_schedule.py) and the
    command builds through the registry: "regen" is its braking schedule."""
    modules = Path(ss.__file__).parent.glob("*_schedule.py")
    registry = {p.stem.removesuffix("_schedule") for p in modules} - {"shift"} | {"general"}
    assert set(KINDS) == registry
    assert main(["schedule", "--kind", "regen", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["kind"] == "regen" and doc["params"]["generating"] is True


def test_cli_schedule_bad_suffix_exits_2(tmp_path, capsys):
    assert main(["schedule", "--kind", "dynamic", "--out", str(tmp_path / "x.txt")]) == 2
    assert "use a .toml or .csv" in capsys.readouterr().err


def test_figures_are_written(tmp_path):
    raw = economic_schedule(VEH, adjusted=False)
    paths = [
        plot_acceleration_curves(VEH, tmp_path / "f1.png"),
        plot_schedule(DYN, tmp_path / "f2.png"),
        plot_efficiency_map(VEH, tmp_path / "f3.png", t0_nm=300.0),
        plot_efficiency_along_torque(VEH, tmp_path / "f4.png", 300.0),
        plot_schedule(raw, tmp_path / "f5.png"),
        plot_schedule(ECO, tmp_path / "f6.png", before=raw),
    ]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 15_000


def test_raw_economic_lines_touch_and_are_not_for_driving():
    raw = economic_schedule(VEH, adjusted=False)
    up, dn = raw.upshift[0], raw.downshift[0]
    np.testing.assert_allclose(up.speed_kmh, dn.speed_kmh)  # a and a' at the same speed A
    assert "not for driving" in raw.notes
