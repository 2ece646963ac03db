"""Shift detection, rig/sim matching and gear agreement on hand-built gear traces."""

import numpy as np
import pandas as pd
import pytest

from rigval.analysis.shift_events import (
    detect_shifts,
    gear_agreement_pct,
    match_shifts,
    shift_analysis,
)


def test_detect_up_and_down_skipping_neutral_and_nan():
    t = np.arange(8.0)
    g = np.array([1, 1, 0, 2, 2, np.nan, 1, 1])
    ev = detect_shifts(t, g)
    assert ev["kind"].tolist() == ["up", "down"]
    assert ev["time_s"].tolist() == [3.0, 6.0]
    assert ev[["from_gear", "to_gear"]].values.tolist() == [[1, 2], [2, 1]]


def test_match_closest_one_to_one_and_unmatched():
    rig = pd.DataFrame(
        {
            "kind": ["up", "down", "up"],
            "from_gear": [1, 2, 1],
            "to_gear": [2, 1, 2],
            "time_s": [10.0, 20.0, 50.0],
        }
    )
    sim = pd.DataFrame(
        {"kind": ["up", "down"], "from_gear": [1, 2], "to_gear": [2, 1], "time_s": [9.5, 21.0]}
    )
    m = match_shifts(rig, sim, window_s=5)
    assert m["offset_s"].tolist()[:2] == [0.5, -1.0]
    assert np.isnan(m["sim_time_s"].iat[2]) and m["rig_time_s"].iat[2] == 50.0


def test_gear_agreement_and_summary():
    t = np.arange(0, 10, 0.5)
    rig_g = np.where(t < 4.0, 1, 2)
    sim_g = np.where(t < 5.0, 1, 2)
    v = 10 * t
    aligned = pd.DataFrame(
        {
            "time_s": t,
            "rig.gear": rig_g,
            "sim.gear": sim_g,
            "rig.vehicle_speed_kmh": v,
            "sim.vehicle_speed_kmh": v,
        }
    )
    assert gear_agreement_pct(rig_g, sim_g) == pytest.approx(100 * 18 / 20)
    events, summary = shift_analysis(aligned)
    assert summary["counts"] == {"rig": {"up": 1, "down": 0}, "sim": {"up": 1, "down": 0}}
    assert summary["matches"] == 1 and summary["mean_offset_s"] == pytest.approx(-1.0)
    assert events["rig_speed_kmh"].iat[0] == 40 and events["sim_speed_kmh"].iat[0] == 50
