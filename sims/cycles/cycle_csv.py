"""Cycle CSV files, shipped or the user's: `time_s`, one speed column, optional grade and phase.

The speed may be `speed_mph` (as EPA publishes its cycles), `speed_kmh` or `speed_mps`.
Every bad input is a one-line RigvalError naming the file and, for a bad value, the CSV line
(blank lines are skipped but counted) and the column.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pandas as pd

from rigval.base.errors import RigvalError
from rigval.sims.cycles.cycle import KMH_PER_MPS, MPS_PER_MPH, Cycle

SPEED_COLUMNS = ("speed_mph", "speed_kmh", "speed_mps")


def speed_to_mps(values: np.ndarray, column: str) -> np.ndarray:
    """Speeds in the unit `column` names (one of SPEED_COLUMNS) converted to m/s."""
    if column == "speed_mph":
        return values * MPS_PER_MPH
    if column == "speed_kmh":
        return values / KMH_PER_MPS
    return values


def _read_rows(path: Path) -> tuple[list[str], list[list[str]], np.ndarray]:
    """Header cells, data rows (cells stripped) and each row's CSV line number."""
    rows, lines = [], []
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            for row in reader:
                cells = [c.strip() for c in row]
                if any(cells):
                    rows.append(cells)
                    lines.append(reader.line_num)
    except FileNotFoundError:
        raise RigvalError(f"cycle file not found: {path}") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise RigvalError(f"cannot read cycle CSV {path}: {reason.splitlines()[0]}") from None
    if not rows:
        raise RigvalError(f"{path}: empty file (need a header with time_s and a speed column)")
    return rows[0], rows[1:], np.array(lines[1:], dtype=np.int64)


def _column(cells: list[str], lines: np.ndarray, name: str, path: Path) -> np.ndarray:
    """One column as finite floats; the first bad cell names its line."""
    values = pd.to_numeric(pd.Series(cells, dtype=object), errors="coerce").to_numpy(float)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        k = int(bad[0])
        raise RigvalError(
            f"{path}: line {lines[k]}, column {name}: not a finite number: {cells[k]!r}")
    return values


def _speed_column(header: list[str], path: Path) -> str:
    given = [c for c in SPEED_COLUMNS if c in header]
    if not given:
        raise RigvalError(f"{path}: missing column speed_kmh (or speed_mph or speed_mps)")
    if len(given) > 1:
        raise RigvalError(f"{path}: give one speed column, got {' and '.join(given)}")
    return given[0]


def read_cycle_csv(path: str | Path, name: str | None = None) -> Cycle:
    """A validated cycle from a CSV file, named `name` (default: the file's stem)."""
    path = Path(path)
    header, rows, lines = _read_rows(path)
    duplicated = sorted({c for c in header if header.count(c) > 1})
    if duplicated:
        raise RigvalError(f"{path}: duplicate column {duplicated[0]!r}")
    if "time_s" not in header:
        raise RigvalError(f"{path}: missing column time_s")
    speed_col = _speed_column(header, path)
    for row, line in zip(rows, lines, strict=True):
        if len(row) != len(header):
            raise RigvalError(f"{path}: line {line}: expected {len(header)} values, got {len(row)}")
    if len(rows) < 2:
        raise RigvalError(f"{path}: need at least 2 rows, got {len(rows)}")
    cols = dict(zip(header, zip(*rows, strict=True), strict=True))
    t = _column(cols["time_s"], lines, "time_s", path)
    v = _column(cols[speed_col], lines, speed_col, path)
    step = np.flatnonzero(np.diff(t) <= 0)
    if step.size:
        k = int(step[0]) + 1
        raise RigvalError(f"{path}: line {lines[k]}, column time_s: time {t[k]:g} not increasing "
                          f"(previous {t[k - 1]:g})")
    neg = np.flatnonzero(v < 0)
    if neg.size:
        k = int(neg[0])
        raise RigvalError(f"{path}: line {lines[k]}, column {speed_col}: negative speed {v[k]:g}")
    grade = _column(cols["grade_pct"], lines, "grade_pct", path) if "grade_pct" in cols else None
    phase = np.array(cols["phase"], dtype=str) if "phase" in cols else None
    return Cycle(name or path.stem, t, speed_to_mps(v, speed_col), grade, phase)
