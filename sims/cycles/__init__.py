"""Drive cycles: NEDC generated from UNECE R83/R101, UDDS/HWFET from 40 CFR 86, user CSVs.

`load_cycle("nedc" | "udds" | "hwfet" | "path/to/file.csv") -> Cycle`. Speeds are m/s
inside; `Cycle.speed_at(t)` samples the piecewise-linear target at any time.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from rigval.base.errors import RigvalError
from rigval.sims.cycles.nedc import nedc_breakpoints

HERE = Path(__file__).resolve().parent
KMH_PER_MPS = 3.6
MPS_PER_MPH = 0.44704  # exact, by definition of the international mile


@dataclass(frozen=True)
class Cycle:
    """A target-speed trace: strictly increasing time_s, speed_mps >= 0, optional grade_pct."""

    name: str
    time_s: np.ndarray
    speed_mps: np.ndarray
    grade_pct: np.ndarray | None = None

    def speed_at(self, t_s) -> np.ndarray:
        """Target speed (m/s) at time(s) t_s, linear between points, held beyond the ends."""
        return np.interp(t_s, self.time_s, self.speed_mps)

    def grade_at(self, t_s) -> np.ndarray:
        """Road grade (%) at time(s) t_s; zero when the cycle has none."""
        if self.grade_pct is None:
            return np.zeros_like(np.asarray(t_s, float))
        return np.interp(t_s, self.time_s, self.grade_pct)

    @property
    def speed_kmh(self) -> np.ndarray:
        return self.speed_mps * KMH_PER_MPS

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def distance_km(self) -> float:
        """Distance of the piecewise-linear trace (trapezoidal, exact for it)."""
        return float(np.trapezoid(self.speed_mps, self.time_s) / 1000.0)

    @property
    def max_speed_kmh(self) -> float:
        return float(self.speed_mps.max() * KMH_PER_MPS)


def nedc() -> Cycle:
    """NEDC (4 x ECE-15 + EUDC, 1180 s) sampled at 1 Hz; every breakpoint is a whole second."""
    t_bp, v_bp_kmh = nedc_breakpoints()
    t = np.arange(0.0, t_bp[-1] + 1.0)
    return Cycle("nedc", t, np.interp(t, t_bp, v_bp_kmh) / KMH_PER_MPS)


def _shipped_mph(name: str) -> Cycle:
    df = pd.read_csv(HERE / f"{name}.csv")
    return Cycle(name, df["time_s"].to_numpy(float), df["speed_mph"].to_numpy(float) * MPS_PER_MPH)


BUILTIN = {
    "nedc": nedc,
    "udds": lambda: _shipped_mph("udds"),
    "hwfet": lambda: _shipped_mph("hwfet"),
}


def _column(df: pd.DataFrame, name: str, path: Path) -> np.ndarray:
    values = pd.to_numeric(df[name], errors="coerce").to_numpy(float)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        row = int(bad[0])
        raise RigvalError(
            f"{path}: line {row + 2}, column {name}: not a finite number: {df[name].iloc[row]!r}"
        )
    return values


def read_cycle_csv(path: str | Path, text: str | None = None) -> Cycle:
    """Read a user cycle: time_s and speed_kmh or speed_mps (optional grade_pct), validated;
    from `text` (the content of a file named `path`, e.g. a recording's attachment) if given."""
    path = Path(path)
    try:
        df = pd.read_csv(path if text is None else io.StringIO(text), dtype=str,
                         skipinitialspace=True)
    except FileNotFoundError:
        raise RigvalError(f"cycle file not found: {path}") from None
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise RigvalError(f"cannot read cycle CSV {path}: {str(exc).splitlines()[0]}") from None
    df.columns = [str(c).strip() for c in df.columns]
    if "time_s" not in df.columns:
        raise RigvalError(f"{path}: missing column time_s")
    speed_col = next((c for c in ("speed_kmh", "speed_mps") if c in df.columns), None)
    if speed_col is None:
        raise RigvalError(f"{path}: missing column speed_kmh (or speed_mps)")
    if len(df) < 2:
        raise RigvalError(f"{path}: need at least 2 rows, got {len(df)}")
    t = _column(df, "time_s", path)
    v = _column(df, speed_col, path)
    step = np.flatnonzero(np.diff(t) <= 0)
    if step.size:
        row = int(step[0]) + 1
        raise RigvalError(f"{path}: line {row + 2}, column time_s: time {t[row]:g} not increasing")
    neg = np.flatnonzero(v < 0)
    if neg.size:
        row = int(neg[0])
        raise RigvalError(f"{path}: line {row + 2}, column {speed_col}: negative speed {v[row]:g}")
    grade = _column(df, "grade_pct", path) if "grade_pct" in df.columns else None
    speed_mps = v / KMH_PER_MPS if speed_col == "speed_kmh" else v
    return Cycle(path.stem, t, speed_mps, grade)


def load_cycle(name_or_path: str | Path) -> Cycle:
    """A built-in cycle by name (nedc, udds, hwfet) or a user CSV by path."""
    key = str(name_or_path).lower()
    if key in BUILTIN:
        return BUILTIN[key]()
    path = Path(name_or_path)
    if path.suffix.lower() != ".csv" and not path.exists():
        raise RigvalError(
            f"unknown cycle {str(name_or_path)!r}: choose {', '.join(BUILTIN)} or a CSV file"
        )
    return read_cycle_csv(path)
