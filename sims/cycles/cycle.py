"""`Cycle`: a drive cycle's target-speed trace, m/s inside, sampled piecewise-linearly."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigval.base.constants import KMH_PER_MPS
from rigval.base.errors import RigvalError

MPS_PER_MPH = 0.44704  # exact, by definition of the international mile


@dataclass(frozen=True)
class Cycle:
    """A target-speed trace: strictly increasing time_s, speed_mps >= 0, optional grade_pct
    and an optional phase label per point (as a cycle CSV's `phase` column gives it)."""

    name: str
    time_s: np.ndarray
    speed_mps: np.ndarray
    grade_pct: np.ndarray | None = None
    phase: np.ndarray | None = None  # str per point

    def speed_at(self, t_s) -> np.ndarray:
        """Target speed (m/s) at time(s) t_s, linear between points, held beyond the ends."""
        return np.interp(t_s, self.time_s, self.speed_mps)

    def grade_at(self, t_s) -> np.ndarray:
        """Road grade (%) at time(s) t_s; zero when the cycle has none."""
        if self.grade_pct is None:
            return np.zeros_like(np.asarray(t_s, float))
        return np.interp(t_s, self.time_s, self.grade_pct)

    def repeated(self, times: int) -> Cycle:
        """This cycle driven `times` times back to back (the shared end/start point kept
        once), grade and phases repeated with it."""
        if isinstance(times, bool) or not isinstance(times, int) or times < 1:
            raise RigvalError(f"cycle repeats must be a whole number >= 1, got {times!r}")
        if times == 1:
            return self
        t, span = self.time_s - self.time_s[0], self.duration_s
        ts = np.concatenate([t[:-1] + k * span for k in range(times)]
                            + [t[-1:] + (times - 1) * span]) + self.time_s[0]

        def tile(a):
            return None if a is None else np.concatenate([a[:-1]] * times + [a[-1:]])

        return Cycle(f"{self.name}x{times}", ts, tile(self.speed_mps), tile(self.grade_pct),
                     tile(self.phase))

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
