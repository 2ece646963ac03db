"""The user files a simulation reads: a cycle CSV, a vehicle TOML (and the motor map it
references) and a shift-schedule file, checked and read once so a recording can carry them."""

import os
from collections.abc import Callable, Mapping
from pathlib import Path

from rigval.base.errors import RigvalError
from rigval.sims.cycles import read_cycle_csv
from rigval.sims.shift_schedule import load_schedule
from rigval.sims.vehicle import load_vehicle

# kind -> the suffixes that make a value a file (else a built-in name or a label) and its loader
FILE_KINDS: dict[str, tuple[tuple[str, ...], Callable]] = {
    "cycle": ((".csv",), read_cycle_csv),
    "vehicle": ((".toml",), load_vehicle),
    "schedule": ((".toml", ".csv"), load_schedule),
}


def names_file(kind: str, value: object) -> bool:
    """Whether a cycle/vehicle/schedule value names a file (by its suffix, as the loaders
    decide), rather than a built-in name such as "nedc" or a free label."""
    return (isinstance(value, str | os.PathLike)
            and Path(value).suffix.lower() in FILE_KINDS[kind][0])


def _content(path: Path, kind: str) -> tuple[str, bytes]:
    try:
        return path.name, path.read_bytes()
    except OSError as exc:
        raise RigvalError(f"cannot read {kind} file {path}: {exc.strerror}") from None


def input_files(refs: Mapping[str, object]) -> dict[str, tuple[str, bytes]]:
    """Kind -> (file name, content) of each file `refs` names under cycle, vehicle and
    schedule, each first loaded (a missing or bad file fails here, before any recording),
    plus `motor_map`, the motor-map CSV a vehicle file references, when it exists."""
    out: dict[str, tuple[str, bytes]] = {}
    for kind, (_, load) in FILE_KINDS.items():
        value = refs.get(kind)
        if not names_file(kind, value):
            continue
        path = Path(value)
        loaded = load(path)
        out[kind] = _content(path, kind)
        if kind == "vehicle":
            table = loaded.motor.efficiency.table_path
            if table is not None and table.is_file():
                out["motor_map"] = _content(table, "motor map")
    return out
