"""Chart axes for the SVG figures: data ranges, 1/2/5 x 10^n ticks and their labels, and the
linear map from data to pixels."""

import math
from dataclasses import dataclass

import numpy as np


def nice_step(span: float, target: int, integer: bool = False) -> float:
    """The 1, 2 or 5 x 10^n tick spacing giving about `target` intervals over `span`."""
    raw = span / max(target, 1)
    if not math.isfinite(raw) or raw <= 0:
        return 1.0
    exp = math.floor(math.log10(raw))
    frac = raw / 10**exp
    # the nearest of 1, 2, 5, 10 on a log scale (d3's thresholds: sqrt(2), sqrt(10), sqrt(50))
    step = next(m for m, up_to in ((1, 1.414), (2, 3.162), (5, 7.071), (10, 11.0))
                if frac < up_to) * 10.0**exp
    return max(step, 1.0) if integer else step


def tick_labels(ticks: np.ndarray, step: float) -> list[str]:
    """Tick values printed with the decimals their step needs (0.5 -> one, 20 -> none)."""
    decimals = max(0, -math.floor(math.log10(step) + 1e-9))
    return [f"{v + 0.0:.{decimals}f}" for v in ticks]  # + 0.0: no "-0"


@dataclass(frozen=True)
class Axis:
    """One axis: data range [lo, hi] drawn over pixels [px0, px1] (px1 < px0 for y, whose
    pixels grow downwards), its ticks and tick labels."""

    lo: float
    hi: float
    px0: float
    px1: float
    ticks: tuple[float, ...]
    labels: tuple[str, ...]

    def px(self, values) -> np.ndarray:
        """Data values as pixel positions (NaN stays NaN)."""
        v = np.asarray(values, dtype=np.float64)
        return self.px0 + (v - self.lo) * ((self.px1 - self.px0) / (self.hi - self.lo))


def data_range(lo: float, hi: float, pad: float) -> tuple[float, float]:
    """[lo, hi] widened by `pad` of its span on each side; a single value gets +-0.5 (or 5 %)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return 0.0, 1.0
    if hi - lo <= 1e-12 * max(abs(lo), abs(hi), 1.0):
        half = max(0.5, 0.05 * abs(lo))
        return lo - half, hi + half
    margin = pad * (hi - lo)
    return lo - margin, hi + margin


def make_axis(lo: float, hi: float, px0: float, px1: float, *, integer: bool = False,
              ticks: tuple[list[float], list[str]] | None = None) -> Axis:
    """An axis over [lo, hi] with nice ticks inside it (about one per 90 px along x, 40 px
    along y), or the given (positions, labels)."""
    if ticks is not None:
        return Axis(lo, hi, px0, px1, tuple(map(float, ticks[0])), tuple(ticks[1]))
    target = max(2, round(abs(px1 - px0) / (90 if px1 > px0 else 40)))
    step = nice_step(hi - lo, target, integer)
    k = np.arange(math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9) + 1)
    values = np.round(k * step, 12)
    return Axis(lo, hi, px0, px1, tuple(values.tolist()), tuple(tick_labels(values, step)))
