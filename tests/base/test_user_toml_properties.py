"""Property tests of the user TOML files (vehicle, criteria, rig profile, signal map): any
mutation of a valid file is loaded or refused with a RigvalError, never another exception."""

import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

from rigval.acquisition.dbc import load_dbc_text, rig_dbc_path
from rigval.acquisition.rig_profile import load_profile
from rigval.acquisition.signal_map import load_signal_map, resolve_signals
from rigval.analysis.reports.criteria import load_criteria
from rigval.base.errors import RigvalError
from rigval.sims.vehicle import DEFAULT_VEHICLE, load_vehicle
from tests.acquisition.supplier_rig import SIGNAL_MAP, SUPPLIER_DBC
from tests.toml_mutations import mutated_toml

ROOT = Path(__file__).resolve().parents[2]
PROFILE = (ROOT / "acquisition/profiles/example-rig.toml").read_text(encoding="utf-8").replace(
    '"../dbc/rig.dbc"', repr(str(rig_dbc_path()))) + (
    '\n[signals]\nvehicle_speed_kmh = "VCU_Driver.VehicleSpeed"\n'
    'dc_current_a = { signal = "powertrain/MCU_Power.DcCurrent", scale = -1, offset = 0.5 }\n')
SUPPLIER = {"can0": load_dbc_text(SUPPLIER_DBC)}


def _vehicle(path: Path):
    shutil.copy(DEFAULT_VEHICLE.with_name("c70gb_motor_map.csv"), path.parent)
    return load_vehicle(path)


def _signal_map(path: Path):
    return resolve_signals(SUPPLIER, load_signal_map(path))


# (file text, loader); the loader gets the path of the mutated file
CASES = {
    "vehicle": (DEFAULT_VEHICLE.read_text(encoding="utf-8"), _vehicle),
    "criteria": ((ROOT / "analysis/reports/default_criteria.toml").read_text(encoding="utf-8"),
                 load_criteria),
    "rig_profile": (PROFILE, load_profile),
    "signal_map": (SIGNAL_MAP, _signal_map),
}


@pytest.mark.parametrize("kind", sorted(CASES))
def test_the_unmutated_files_load(kind, tmp_path):
    text, loader = CASES[kind]
    path = tmp_path / f"{kind}.toml"
    path.write_text(text, encoding="utf-8")
    assert loader(path)


def _check(kind: str, tmp_dir: Path, text: str) -> None:
    path = tmp_dir / f"{kind}.toml"
    path.write_text(text, encoding="utf-8")
    try:
        CASES[kind][1](path)
    except RigvalError as exc:
        assert "\n" not in str(exc) and str(exc), repr(exc)


def _property(kind: str, examples: int):
    @settings(max_examples=examples, deadline=None, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture,
                                     HealthCheck.too_slow])
    @given(text=mutated_toml(CASES[kind][0]))
    def test(tmp_path, text):
        _check(kind, tmp_path, text)

    return test


test_vehicle_mutations = _property("vehicle", 40)
test_criteria_mutations = _property("criteria", 40)
test_rig_profile_mutations = _property("rig_profile", 40)
test_signal_map_mutations = _property("signal_map", 40)
test_vehicle_mutations_many = pytest.mark.fuzz(_property("vehicle", 1000))
test_criteria_mutations_many = pytest.mark.fuzz(_property("criteria", 1000))
test_rig_profile_mutations_many = pytest.mark.fuzz(_property("rig_profile", 1000))
test_signal_map_mutations_many = pytest.mark.fuzz(_property("signal_map", 1000))
