"""ISO/TS 18571 rating of one NEDC-length trace at 10 Hz (11,800 samples), banded.

Goal: under 1 s and under 100 MB. Time is the median of warm runs (numba compiled
once beforehand, compile time reported apart); peak memory is traced Python/numpy
allocations during one rating (the DTW checkpoint scratch is allocated by numpy).
"""

import time
import tracemalloc

import numpy as np

from rigval.analysis.metrics import iso18571

N_SAMPLES = 11_800  # 1180 s NEDC at 10 Hz
GOAL_SECONDS = 1.0
GOAL_PEAK_MB = 100.0


def _traces() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(N_SAMPLES) * 0.1
    rng = np.random.default_rng(1)
    ref = np.clip(60 + 55 * np.sin(2 * np.pi * t / 190) * np.sin(2 * np.pi * t / 1180), 0, None)
    cmp_ = np.roll(ref, 7) * 1.02 + rng.normal(0, 0.3, N_SAMPLES)
    return t, ref, cmp_


def run() -> dict:
    t, ref, cmp_ = _traces()
    start = time.perf_counter()
    iso18571(t[:100], ref[:100], cmp_[:100])
    compile_s = time.perf_counter() - start
    times = []
    for _ in range(3):
        start = time.perf_counter()
        result = iso18571(t, ref, cmp_)
        times.append(time.perf_counter() - start)
    tracemalloc.start()
    iso18571(t, ref, cmp_)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    seconds = float(np.median(times))
    peak_mb = peak / 2**20
    return {
        "samples": N_SAMPLES,
        "seconds": round(seconds, 4),
        "peak_mb": round(peak_mb, 1),
        "first_call_compile_s": round(compile_s, 2),
        "overall": round(result.overall, 4),
        "goal": f"< {GOAL_SECONDS} s and < {GOAL_PEAK_MB} MB",
        "meets_goal": bool(seconds < GOAL_SECONDS and peak_mb < GOAL_PEAK_MB),
    }
