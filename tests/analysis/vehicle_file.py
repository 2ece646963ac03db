"""Vehicle files for tests: the shipped C70GB with keys replaced, and a weaker motor."""

import re
from pathlib import Path

import numpy as np

import rigval.sims.vehicles

SHIPPED_TOML = Path(rigval.sims.vehicles.__file__).with_name("c70gb.toml")
# 50 kW instead of 80 kW, best efficiency 0.93 at 5000 rpm instead of 0.956 at 3254 rpm
OTHER_MOTOR = {"peak_power_kw": "50.0", "best_speed_rpm": "5000.0", "best_efficiency": "0.93"}


def vehicle_file(tmp_path: Path, name: str, **keys: str) -> Path:
    """tmp_path/name: the shipped C70GB with each `key = value` line replaced (once each)."""
    text = SHIPPED_TOML.read_text()
    for key, value in keys.items():
        text, n = re.subn(rf"^{key} = .*$", f"{key} = {value}", text, flags=re.M)
        assert n == 1, key
    path = tmp_path / name
    path.write_text(text)
    return path


def rrd_efficiency_map(path: Path) -> np.ndarray:
    """The efficiency-map image logged in a report.rrd, as its flat RGB buffer."""
    from rerun.chunk import RrdReader

    for chunk in RrdReader(path).stream():
        if chunk.entity_path == "/operating_points/efficiency_map":
            return np.array(chunk.to_record_batch().to_pydict()["Image:buffer"][0][0])
    raise AssertionError(f"{path}: no efficiency map")
