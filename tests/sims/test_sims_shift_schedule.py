"""Shift schedules as data: line evaluation, paper sec 4.3 logic, files and validation."""

import numpy as np
import pytest

from rigval.base.errors import RigvalError
from rigval.sims import shift_schedule as ss
from tests.sims.reference_car import reference_car

VEH = reference_car()  # fixed MODEL-NOTES values: the shipped file is calibrated


def test_line_ends_and_interpolation():
    ln = ss.make_line([(20, 0.0), (60, 1.0)], "t")
    np.testing.assert_allclose(ln.throttle_at([10, 20, 40, 60, 70]), [-np.inf, 0.0, 0.5, 1.0, np.inf])
    step = ss.make_line([(30, 0.0), (30, 1.0)], "t")  # vertical: speed-only
    np.testing.assert_allclose(step.throttle_at([29.9, 30.0, 30.1]), [-np.inf, 1.0, np.inf])


def test_paper_logic_with_throttle_dependent_lines():
    up = ss.make_line([(20, 0.0), (60, 1.0)], "up")
    dn = ss.make_line([(10, 0.0), (50, 1.0)], "down")
    s = ss.ShiftSchedule("t", "custom", (up,), (dn,))
    ss.validate(s, 2)
    assert s.decide(1, 40.0, 0.4) == 2  # 0.4 < up-line throttle 0.5
    assert s.decide(1, 40.0, 0.6) == 1
    assert s.decide(2, 30.0, 0.6) == 1  # 0.6 > down-line throttle 0.5
    assert s.decide(2, 30.0, 0.4) == 2
    assert s.decide(2, 5.0, 0.0) == 1  # below the down line: always down (braking = throttle 0)
    assert s.decide(1, 70.0, 1.0) == 2  # beyond the up line's top: always up


def test_general_schedule_is_speed_only_with_eq2_offset():
    g = ss.resolve_schedule("general", VEH)
    assert g.kind == "speed-only" and g.n_gears == 2
    v_dn = 40.0 * (1 - 0.40 * (1 - 5.36 / 8.45))
    assert g.downshift[0].speed_kmh[0] == pytest.approx(v_dn)
    assert [g.decide(1, 39.0, a) for a in (0.0, 1.0)] == [1, 1]
    assert [g.decide(1, 41.0, a) for a in (0.0, 1.0)] == [2, 2]
    assert g.decide(2, v_dn + 0.5, 1.0) == 2 and g.decide(2, v_dn - 0.5, 0.0) == 1


def test_compiled_decision_matches_python_for_three_gears():
    s = ss.ShiftSchedule(
        "three", "custom",
        (ss.make_line([(15, 0.0), (40, 1.0)], "u1"), ss.make_line([(50, 0.0), (50, 0.3), (80, 1.0)], "u2")),
        (ss.make_line([(10, 0.0), (30, 1.0)], "d1"), ss.make_line([(40, 0.0), (70, 1.0)], "d2")),
    )
    ss.validate(s)
    arrays = s.compiled()
    rng = np.random.default_rng(0)
    for _ in range(400):
        gear, v, a = int(rng.integers(1, 4)), float(rng.uniform(0, 100)), float(rng.uniform(0, 1))
        assert ss.decide_scalar(gear, 3, v, a, *arrays) == s.decide(gear, v, a)


def test_hunting_is_rejected():
    up = ss.make_line([(40, 0.0), (40, 1.0)], "up")
    dn = ss.make_line([(45, 0.0), (45, 1.0)], "down")
    with pytest.raises(RigvalError, match="gears 1-2.*hunting"):
        ss.validate(ss.ShiftSchedule("bad", "custom", (up,), (dn,)))


@pytest.mark.parametrize("suffix", [".toml", ".csv"])
def test_file_round_trip(tmp_path, suffix):
    g = ss.general_schedule(VEH)
    f = tmp_path / f"g{suffix}"
    ss.save_schedule(g, f)
    back = ss.resolve_schedule(f, VEH)
    assert back.upshift == g.upshift and back.downshift == g.downshift
    if suffix == ".toml":
        assert (back.name, back.kind, back.notes) == (g.name, g.kind, g.notes)


@pytest.mark.parametrize(
    "text, match",
    [
        ('kind = "x"\n[[pair]]\nfrom_gear = 1\nup = [[40, 0]]\ndown = [[30, 0]]\n', "missing key name"),
        ('name = "a"\nkind = "x"\n[[pair]]\nfrom_gear = 1\nup = [[40, 0]]\n', r"pair 1: missing key down"),
        ('name = "a"\nkind = "x"\n[[pair]]\nfrom_gear = 1\nup = [[40, 0], [30, 1]]\ndown = [[20, 0]]\n',
         r"pair 1 up: point 2: speeds must not decrease"),
        ('name = "a"\nkind = "x"\n[[pair]]\nfrom_gear = 1\nup = [[40, 1.5]]\ndown = [[20, 0]]\n',
         r"pair 1 up: point 1: throttle 1.5 outside"),
        ('name = "a"\nkind = "x"\n[[pair]]\nfrom_gear = 2\nup = [[40, 0]]\ndown = [[20, 0]]\n',
         r"from_gear must be 1"),
    ],
)
def test_bad_schedule_files_name_the_key(tmp_path, text, match):
    f = tmp_path / "s.toml"
    f.write_text(text)
    with pytest.raises(RigvalError, match=match) as exc:
        ss.load_schedule(f)
    assert str(f) in str(exc.value)


def test_bad_csv_and_gear_count(tmp_path):
    f = tmp_path / "s.csv"
    f.write_text("from_gear,line,speed_kmh,throttle\n1,up,40,0\n1,sideways,30,0\n")
    with pytest.raises(RigvalError, match=r"line 3, column line"):
        ss.load_schedule(f)
    three = ss.speed_only_schedule([30, 60], [20, 50], "three")
    want = (r"'three' \(lines for 3 gears\) needs a vehicle with 3 gears; "
            r"vehicle 'c70gb' \(c70gb.toml\) has 2 gears$")
    with pytest.raises(RigvalError, match=want):
        ss.resolve_schedule(three, VEH)
    with pytest.raises(RigvalError, match="unknown schedule 'fastest'"):
        ss.resolve_schedule("fastest", VEH)


def test_registry_extends_resolution():
    ss.register_schedule("test-late", lambda v: ss.general_schedule(v, 55.0))
    try:
        assert ss.resolve_schedule("test-late", VEH).upshift[0].speed_kmh[0] == 55.0
    finally:
        del ss.BUILDERS["test-late"]
