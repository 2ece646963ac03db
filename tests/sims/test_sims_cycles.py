"""Drive cycles: durations, points, distances, and validation of user CSVs."""

import json
import shutil

import numpy as np
import pytest

from rigval.base.errors import RigvalError
from rigval.cli.main import main
from rigval.sims.cycles import HERE, load_cycle


def test_nedc_duration_max_speed_distance():
    c = load_cycle("nedc")
    assert c.duration_s == 1180.0
    assert c.max_speed_kmh == pytest.approx(120.0)
    assert c.distance_km == pytest.approx(11.007, rel=3e-3)
    assert c.distance_km / c.duration_s * 3600 == pytest.approx(33.6, abs=0.05)


def test_nedc_ece15_repeats_and_eudc_shape():
    c = load_cycle("nedc")
    v = c.speed_kmh
    np.testing.assert_allclose(v[0:195], v[195:390])
    assert v[61] == pytest.approx(32.0) and v[1180 - 400 + 336] == pytest.approx(120.0)
    assert c.speed_at(11.5) * 3.6 == pytest.approx(15 / 8)  # 0 -> 15 km/h over 11..15 s


def test_udds_points_and_distance():
    c = load_cycle("udds")
    assert len(c.time_s) == 1370 and c.time_s[-1] == 1369
    assert c.distance_km == pytest.approx(11.99, rel=3e-3)
    assert c.max_speed_kmh == pytest.approx(91.25, abs=0.01)


def test_hwfet_points_and_distance():
    c = load_cycle("hwfet")
    assert len(c.time_s) == 766
    assert c.distance_km == pytest.approx(16.51, rel=3e-3)


def test_user_csv_kmh_and_mps(tmp_path):
    f = tmp_path / "my.csv"
    f.write_text("time_s,speed_kmh\n0,0\n10,36\n20,36\n")
    c = load_cycle(f)
    assert c.name == "my" and c.speed_at(15.0) == pytest.approx(10.0)
    assert c.distance_km == pytest.approx(0.15)
    f.write_text("time_s,speed_mps,grade_pct\n0,0,1\n10,10,2\n")
    c = load_cycle(str(f))
    assert c.speed_at(5.0) == pytest.approx(5.0) and c.grade_at(5.0) == pytest.approx(1.5)


@pytest.mark.parametrize(
    "text, match",
    [
        ("time_s,speed_kmh\n0,0\n1,5\n1,6\n", r"line 4, column time_s"),
        ("time_s,speed_kmh\n0,0\n1,nan\n", r"line 3, column speed_kmh"),
        ("time_s,speed_kmh\n0,0\n1,abc\n", r"line 3, column speed_kmh"),
        ("time_s,speed_kmh\n0,0\n1,-2\n", r"line 3, column speed_kmh: negative"),
        ("time_s,speed\n0,0\n1,2\n", r"missing column speed_kmh \(or speed_mph or speed_mps\)"),
        ("t,speed_kmh\n0,0\n1,2\n", r"missing column time_s"),
        # every bad row is named by its CSV line (blank lines count), in a one-line message
        ("time_s,speed_mph\n0,0\n\n1,abc\n", r"line 4, column speed_mph: not a finite number: 'abc'$"),
        ("time_s,speed_mph\n0,0\n1,NaN\n", r"line 3, column speed_mph: not a finite number: 'NaN'$"),
        ("time_s,speed_mph\n0,0\nnan,1\n", r"line 3, column time_s: not a finite number: 'nan'$"),
        ("time_s,speed_mph\n0,0\n1,inf\n", r"line 3, column speed_mph: not a finite number: 'inf'$"),
        ("time_s,speed_mph\n0,0\n1,\n", r"line 3, column speed_mph: not a finite number: ''$"),
        ("time_s,speed_mps\n0,0\n1,2\n\n\n3,-0.5\n", r"line 6, column speed_mps: negative speed -0.5$"),
        ("time_s,speed_mph\n0,0\n2,1\n2,3\n", r"line 4, column time_s: time 2 not increasing \(previous 2\)$"),
        ("time_s,speed_mph\n0,0\n2,1\n1,3\n", r"line 4, column time_s: time 1 not increasing \(previous 2\)$"),
        ("time_s,speed_mph\n0,0\n1,2,3\n", r"line 3: expected 2 values, got 3$"),
        ("time_s,speed_mph,speed_kmh\n0,0,0\n1,2,3\n", r"give one speed column, got speed_mph and speed_kmh$"),
        ("time_s,time_s,speed_mph\n0,0,0\n1,1,2\n", r"duplicate column 'time_s'$"),
        ("time_s,speed_mph\n0,0\n", r"need at least 2 rows, got 1$"),
        ("\n\n", r"empty file"),
        ("time_s,speed_mph,grade_pct\n0,0,1\n1,2,x\n", r"line 3, column grade_pct: not a finite number: 'x'$"),
    ],
)
def test_bad_user_csv_names_row_and_column(tmp_path, text, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(RigvalError, match=match) as exc:
        load_cycle(f)
    assert str(f) in str(exc.value)
    assert str(exc.value).startswith(str(f)) and "\n" not in str(exc.value)


def test_unknown_cycle_and_missing_file():
    with pytest.raises(RigvalError, match="unknown cycle"):
        load_cycle("wltc9")
    with pytest.raises(RigvalError, match="not found"):
        load_cycle("/no/such/cycle.csv")


def test_shipped_udds_table_loads_as_a_user_cycle(tmp_path):
    copy = tmp_path / "my.csv"
    shutil.copyfile(HERE / "udds.csv", copy)
    user, builtin = load_cycle(copy), load_cycle("udds")
    assert user.name == "my" and builtin.name == "udds"
    assert np.array_equal(user.time_s, builtin.time_s)
    assert np.array_equal(user.speed_mps, builtin.speed_mps)
    assert builtin.speed_mps.max() == pytest.approx(56.7 * 0.44704)  # 40 CFR 86 App. I: 56.7 mph


def test_shipped_udds_copy_drives_like_the_builtin_in_the_cli(tmp_path, capsys):
    copy = tmp_path / "my.csv"
    shutil.copyfile(HERE / "udds.csv", copy)
    runs = {}
    for cycle in ("udds", str(copy)):
        assert main(["sim", "--cycle", cycle, "--dt", "0.05", "--json"]) == 0
        runs[cycle] = json.loads(capsys.readouterr().out)
    mine, builtin = runs[str(copy)], runs["udds"]
    assert mine.pop("cycle") == "my" and builtin.pop("cycle") == "udds"
    assert mine == builtin


def test_speed_units_and_optional_phase(tmp_path):
    f = tmp_path / "epa.csv"
    f.write_text("phase,time_s,speed_mph\ncold,0,0\ncold,10,10\nhot,20,10\n")
    c = load_cycle(f)
    assert c.speed_at(10.0) == pytest.approx(4.4704)  # 10 mph, exact mile
    assert c.phase.tolist() == ["cold", "cold", "hot"]
    f.write_text("time_s,speed_kmh\n0,0\n10,36\n")
    assert load_cycle(f).phase is None and load_cycle(f).speed_at(10.0) == pytest.approx(10.0)


def test_undecodable_file_is_a_user_error(tmp_path):
    f = tmp_path / "latin1.csv"
    f.write_bytes("time_s,speed_kmh\n0,0\n1,\xb5\n".encode("latin-1"))
    with pytest.raises(RigvalError, match=r"cannot read cycle CSV .*latin1\.csv: .*codec"):
        load_cycle(f)
