"""Operating-point distributions and mean efficiency on hand-built traces."""

import numpy as np
import pandas as pd
import pytest

from rigval.analysis.operating_points import default_edges, distribution, operating_points


def test_time_and_energy_weights_hand_case():
    t = np.arange(0, 10.0, 1.0)  # 10 samples of 1 s
    n = np.where(t < 5, 1000.0, 4000.0)
    q = np.where(t < 5, 100.0, -50.0)
    eta = np.where(t < 5, 0.9, 0.8)
    se, te = default_edges()
    time_grid, energy_grid, s = distribution(t, n, q, se, te, eta)
    assert time_grid.sum() == pytest.approx(10.0)
    p1 = 1000 * 2 * np.pi / 60 * 100  # W
    p2 = 4000 * 2 * np.pi / 60 * 50
    assert s["motoring_energy_kwh"] == pytest.approx(5 * p1 / 3.6e6)
    assert s["generating_energy_kwh"] == pytest.approx(5 * p2 / 3.6e6)
    assert energy_grid.sum() == pytest.approx(5 * (p1 + p2) / 3.6e6)
    assert s["mean_efficiency_time"] == pytest.approx(0.85)
    assert s["mean_efficiency_energy"] == pytest.approx((0.9 * p1 + 0.8 * p2) / (p1 + p2))
    i = np.searchsorted(se, 1000.0, side="right") - 1
    j = np.searchsorted(te, 100.0, side="right") - 1
    assert time_grid[i, j] == pytest.approx(5.0)


def test_operating_points_rig_and_sim_with_model():
    t = np.arange(0, 5.0, 1.0)
    aligned = pd.DataFrame(
        {
            "time_s": t,
            "rig.motor_speed_rpm": 3000.0,
            "rig.motor_torque_nm": 100.0,
            "sim.motor_speed_rpm": 3000.0,
            "sim.motor_torque_nm": 90.0,
        }
    )
    op = operating_points(aligned, efficiency_fn=lambda n, q: np.full_like(n, 0.93))
    assert set(op.time_s) == {"rig", "sim"}
    assert op.summary["rig"]["mean_efficiency_time"] == pytest.approx(0.93)
    assert op.summary["sim"]["efficiency_source"] == "rigval.sims.motor"
    assert operating_points(pd.DataFrame({"time_s": t})) is None
