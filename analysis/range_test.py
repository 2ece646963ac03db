"""End of a range test to depletion: the rig's SOC reaches the vehicle's lower limit, or the
rig can no longer follow the trace (SAE J1634's end-of-test criterion), else the recording's end.

Trace lost: the rig's speed below the 40 CFR 600.109 band (2 mph under the lowest target
within +-1 s, `drive_quality.speed_tolerance_violations`) for TRACE_LOST_S or longer. The CFR
allows excursions shorter than 2 s (600.109(b)(2), 86.115(c)); J1634 ends the test at the
first excursion it does not allow, so the test ends at the start of that excursion: the last
moment the rig still followed. Excursions above the band do not end it.
"""

from dataclasses import dataclass

import numpy as np

from rigval.analysis import drive_quality

TRACE_LOST_S = drive_quality.TOLERANCE_ALLOWED_S  # 2 s, 40 CFR 600.109(b)(2)
END_REASONS = ("soc_min", "trace_lost", "end_of_recording")


@dataclass(frozen=True)
class EndOfTest:
    """Why and when the test ended; `violation` is the excursion that lost the trace."""

    reason: str  # one of END_REASONS
    time_s: float
    violation: dict | None = None


def soc_min_time_s(time_s: np.ndarray, soc_pct: np.ndarray, soc_min_pct: float) -> float | None:
    """First time the SOC falls to soc_min_pct from above (linear between samples); None if
    it never does (a session that starts at or below the limit is not a depletion test)."""
    t = np.asarray(time_s, dtype=np.float64)
    y = np.asarray(soc_pct, dtype=np.float64)
    finite = np.flatnonzero(np.isfinite(y))
    t, y = t[finite], y[finite]
    above = np.flatnonzero(y > soc_min_pct)
    if not above.size:
        return None
    below = np.flatnonzero(y[above[0] :] <= soc_min_pct)
    if not below.size:
        return None
    k = int(above[0] + below[0])
    j = k - 1
    frac = (y[j] - soc_min_pct) / (y[j] - y[k])
    return float(t[j] + frac * (t[k] - t[j]))


def trace_lost(time_s: np.ndarray, target_kmh: np.ndarray, speed_kmh: np.ndarray) -> dict | None:
    """The first speed excursion below the tolerance band lasting TRACE_LOST_S, or None."""
    t = np.asarray(time_s, dtype=np.float64)
    target = np.asarray(target_kmh, dtype=np.float64)
    v = np.asarray(speed_kmh, dtype=np.float64)
    ok = np.isfinite(t) & np.isfinite(target) & np.isfinite(v)
    if ok.sum() < 3:
        return None
    found = drive_quality.speed_tolerance_violations(
        t[ok], target[ok], v[ok], allowed_s=TRACE_LOST_S
    )
    return next((x for x in found if x["side"] == "below"), None)


def end_of_test(
    time_s: np.ndarray,
    soc_pct: np.ndarray | None,
    soc_min_pct: float,
    target_kmh: np.ndarray | None,
    speed_kmh: np.ndarray | None,
) -> EndOfTest:
    """The earlier of the SOC reaching soc_min_pct and the trace being lost, else the
    recording's last sample."""
    t = np.asarray(time_s, dtype=np.float64)
    ends = []
    if soc_pct is not None:
        at = soc_min_time_s(t, soc_pct, soc_min_pct)
        if at is not None:
            ends.append(EndOfTest("soc_min", at))
    if target_kmh is not None and speed_kmh is not None:
        lost = trace_lost(t, target_kmh, speed_kmh)
        if lost is not None:
            ends.append(EndOfTest("trace_lost", lost["start_s"], lost))
    if not ends:
        return EndOfTest("end_of_recording", float(t[-1]) if t.size else 0.0)
    return min(ends, key=lambda e: e.time_s)
