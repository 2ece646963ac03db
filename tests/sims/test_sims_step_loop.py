"""The step loop's layout: every output and summary column has its named index, and the
parameter tuple carries exactly the types numba compiled for."""

import numpy as np

from rigval.base.signals import SIM_RESULT_COLUMNS
from rigval.sims import step_loop
from rigval.sims.simulate import pack_params, simulate
from rigval.sims.step_loop import SUMMARY_NAMES, LoopParams
from tests.sims.reference_car import reference_car


def _constants(prefix: str) -> dict[str, int]:
    return {k: v for k, v in vars(step_loop).items() if k.startswith(prefix) and k.isupper()}


def test_every_output_column_is_written_once():
    # a column added to SIM_RESULT_COLUMNS without an OUT_ index would stay 0 in every frame
    assert sorted(_constants("OUT_").values()) == list(range(len(SIM_RESULT_COLUMNS)))
    assert sorted(_constants("S_").values()) == list(range(len(SUMMARY_NAMES)))


def test_pack_params_gives_each_field_its_declared_type():
    prm = pack_params(reference_car(), 0.01, 95.0, full_throttle=True)
    kinds = {name: type(getattr(prm, name)) for name in LoopParams._fields}
    assert kinds == LoopParams.__annotations__
    assert prm.cells_series == 104.0 and prm.full_throttle is True
    assert prm.motor_model_table is False and prm.braking_schedule is False


def test_recorded_row_matches_columns_by_name():
    f = simulate(reference_car(), "nedc", "general", output_dt_s=1.0).frame
    np.testing.assert_allclose(f["time_s"], np.arange(1181.0), atol=1e-9)
    np.testing.assert_allclose(f["dc_power_kw"], f["dc_voltage_v"] * f["dc_current_a"] / 1e3,
                               rtol=1e-12)
    assert f["distance_km"].is_monotonic_increasing and f["soc_pct"].is_monotonic_decreasing
    assert f["gear"].isin([1, 2]).all() and (f["accel_pedal_pct"] <= 100.0).all()
