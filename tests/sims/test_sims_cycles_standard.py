"""The shipped US06 and WLTC class 3b tables against their published figures."""

import numpy as np

from rigval.sims.cycles import BUILTIN, load_cycle

MPS_PER_MPH = 0.44704


def _km(t: np.ndarray, v_mps: np.ndarray) -> float:
    return float(np.trapezoid(v_mps, t) / 1000.0)


def test_us06_as_epa_publishes_it():
    """40 CFR 86 App. I(g): 600 s, 8.01 mi, top speed 80.3 mph."""
    c = load_cycle("us06")
    assert c.name == "us06" and c.time_s[0] == 0 and c.time_s[-1] == 600 and len(c.time_s) == 601
    assert round(_km(c.time_s, c.speed_mps) / 1.609344, 2) == 8.01
    assert round(c.speed_mps.max() / MPS_PER_MPH, 1) == 80.3
    assert c.distance_km == _km(c.time_s, c.speed_mps)


def test_wltc_class_3b_phases_as_gtr_15_publishes_them():
    """UN GTR No. 15 Annex 1 (class 3b): 1800 s, 23.266 km, top speed 131.3 km/h; phases Low
    0-589 s 3.095 km, Medium 590-1022 s 4.756 km, High 1023-1477 s 7.162 km, Extra High
    1478-1800 s 8.254 km; the sum of the 1 Hz speeds is the GTR's checksum, 83758.6 km/h."""
    c = load_cycle("wltc3b")
    assert c.time_s[-1] == 1800 and len(c.time_s) == 1801
    kmh = np.round(c.speed_mps * 3.6, 1)
    assert kmh.max() == 131.3 and round(float(kmh.sum()), 1) == 83758.6
    assert round(_km(c.time_s, c.speed_mps), 3) == 23.266
    expected = {"low": (0, 589, 3.095), "medium": (590, 1022, 4.756),
                "high": (1023, 1477, 7.162), "extra_high": (1478, 1800, 8.254)}
    assert list(dict.fromkeys(c.phase)) == list(expected)
    for name, (start, end, km) in expected.items():
        t = c.time_s[c.phase == name]
        assert (t[0], t[-1]) == (start, end)
        assert round(_km(t, c.speed_mps[c.phase == name]), 3) == km


def test_every_builtin_cycle_loads_by_name_case_blind():
    for name in BUILTIN:
        assert load_cycle(name.upper()).name == name
