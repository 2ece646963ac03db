"""Motor envelope, McDonald parametric efficiency and the table map against hand calcs."""

import math

import numpy as np
import pytest

from rigval.base.errors import RigvalError
from rigval.sims import motor as m
from tests.sims.reference_car import reference_car

MOTOR = reference_car().motor  # fixed MODEL-NOTES values: the shipped file is calibrated
C = m.parametric_coefficients(MOTOR.efficiency)


def test_envelope_torque_at_1500_and_6000_rpm():
    t = m.max_torque_nm([1500.0, 6000.0, 9500.0], MOTOR)
    assert t[0] == pytest.approx(255.0)
    assert t[1] == pytest.approx(80e3 / (6000 * 2 * math.pi / 60), rel=1e-9)  # 127.3 Nm
    assert t[2] == 0.0
    assert m.max_torque_scalar(6000.0, 255.0, 80e3, 9000.0) == pytest.approx(t[1])


def test_generating_envelope_is_mirrored():
    np.testing.assert_allclose(m.min_torque_nm([1500, 6000], MOTOR),
                               -m.max_torque_nm([1500, 6000], MOTOR))


def test_parametric_coefficients_match_model_notes():
    np.testing.assert_allclose(C, [138.9, 0.4421, 4.645e-6, 0.1157, 3.0], rtol=2e-3)


def test_parametric_efficiency_points():
    eta = m.parametric_efficiency([3000, 1000, 9000, 4500], [127.5, 255, 30, 84.9], C)
    np.testing.assert_allclose(eta, [0.946, 0.776, 0.861, 0.96], atol=6e-4)


def test_generating_efficiency_is_output_over_input():
    w = 3000 * 2 * math.pi / 60
    loss = C[0] + C[1] * w + C[2] * w**3 + C[3] * 100.0**2
    eta = m.parametric_efficiency(3000, -100.0, C)
    assert eta == pytest.approx((w * 100 - loss) / (w * 100))


def test_electrical_power_adds_losses():
    w = 3000 * 2 * math.pi / 60
    p = m.electrical_power_w([3000, 3000, 0], [100.0, -100.0, 0.0], MOTOR)
    loss = C[0] + C[1] * w + C[2] * w**3 + C[3] * 100.0**2
    inv = MOTOR.inverter_efficiency
    np.testing.assert_allclose(p, [(w * 100 + loss) / inv, (-w * 100 + loss) * inv, 0.0])


def test_bilinear_is_exact_for_bilinear_functions():
    xg, yg = np.array([0.0, 1.0, 3.0]), np.array([-2.0, 0.0, 5.0])
    z = 2 + 3 * xg[:, None] - yg[None, :] + 0.5 * xg[:, None] * yg[None, :]
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0, 3, 50), rng.uniform(-2, 5, 50)
    np.testing.assert_allclose(m.bilinear(xg, yg, z, x, y), 2 + 3 * x - y + 0.5 * x * y)
    for xi, yi in zip(x[:5], y[:5], strict=True):
        assert m.bilinear_scalar(xg, yg, z, xi, yi) == pytest.approx(m.bilinear(xg, yg, z, xi, yi))


def test_shipped_table_reproduces_parametric_at_nodes_and_near_between():
    table = m.load_motor_map(MOTOR.efficiency.table_path)
    assert table.torque_nm.min() < 0  # generating quadrant present
    s, t = np.meshgrid(table.speed_rpm, table.torque_nm, indexing="ij")
    np.testing.assert_allclose(table(s, t), m.parametric_efficiency(s, t, C), atol=1e-5)
    assert table(3000, 127.5) == pytest.approx(0.946, abs=3e-3)


def test_bad_table_names_line_and_column(tmp_path):
    bad = tmp_path / "map.csv"
    bad.write_text("speed_rpm,torque_nm,efficiency\n0,0,0.5\n0,10,x\n")
    with pytest.raises(RigvalError, match=r"line 3, column efficiency"):
        m.load_motor_map(bad)
    bad.write_text("speed_rpm,torque_nm,efficiency\n0,0,0.5\n0,10,0.5\n100,0,0.5\n")
    with pytest.raises(RigvalError, match=r"100 rpm, torque 10 Nm is missing"):
        m.load_motor_map(bad)
    bad.write_text("speed_rpm,torque_nm,efficiency\n0,0,1.5\n")
    with pytest.raises(RigvalError, match=r"line 2, column efficiency"):
        m.load_motor_map(bad)
    bad.write_text("speed_rpm,torque_nm,efficiency\n0,0,0.5\n\n0,10,nan\n")  # blank lines count
    with pytest.raises(RigvalError, match=r"line 4, column efficiency: not a finite number: 'nan'$"):
        m.load_motor_map(bad)
    bad.write_text("speed_rpm,torque_nm,efficiency\n0,0,0.5\n-5,10,0.5\n")
    with pytest.raises(RigvalError, match=r"line 3, column speed_rpm: negative speed$"):
        m.load_motor_map(bad)
    with pytest.raises(RigvalError, match=r"motor map not found: .*none\.csv"):
        m.load_motor_map(tmp_path / "none.csv")
