"""Drive cycles: durations, points, distances, and validation of user CSVs."""

import numpy as np
import pytest

from rigval.base.errors import RigvalError
from rigval.sims.cycles import load_cycle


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
        ("time_s,speed_mph\n0,0\n1,2\n", r"missing column speed_kmh"),
        ("t,speed_kmh\n0,0\n1,2\n", r"missing column time_s"),
    ],
)
def test_bad_user_csv_names_row_and_column(tmp_path, text, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(RigvalError, match=match) as exc:
        load_cycle(f)
    assert str(f) in str(exc.value)


def test_unknown_cycle_and_missing_file():
    with pytest.raises(RigvalError, match="unknown cycle"):
        load_cycle("wltc9")
    with pytest.raises(RigvalError, match="not found"):
        load_cycle("/no/such/cycle.csv")
