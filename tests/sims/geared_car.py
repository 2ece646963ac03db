"""The shipped C70GB's vehicle file with other gear ratios: one-gear and N-speed cars."""

import re
from pathlib import Path

from rigval.sims.vehicle import DEFAULT_VEHICLE


def geared_car_toml(path: Path, name: str, ratios: list[float], deltas: list[float]) -> Path:
    """Write the C70GB's file as `path`, named `name`, with these ratios and per-gear delta
    (the motor map referenced by its absolute path); return `path`."""
    text = DEFAULT_VEHICLE.read_text(encoding="utf-8")
    swaps = ((r'^name = "c70gb"', f'name = "{name}"'),
             (r"^ratios = \[.*?\]", f"ratios = {ratios!r}"),
             (r"^rotating_mass_factors = \[.*?\]", f"rotating_mass_factors = {deltas!r}"),
             (r'^table = "c70gb_motor_map.csv"',
              f'table = "{(DEFAULT_VEHICLE.parent / "c70gb_motor_map.csv").as_posix()}"'))
    for pattern, value in swaps:
        text, n = re.subn(pattern, value, text, count=1, flags=re.M)
        assert n == 1, pattern
    path.write_text(text, encoding="utf-8")
    return path


def one_speed_toml(path: Path) -> Path:
    """The C70GB with the single reducer of issue 19's report (8.193, the Nissan Leaf's)."""
    return geared_car_toml(path, "c70gb-one", [8.193], [1.1])


def three_speed_toml(path: Path) -> Path:
    """The C70GB with a short first gear added below its two."""
    return geared_car_toml(path, "c70gb-three", [12.0, 8.45, 5.36], [1.2, 1.122328, 1.024181])
