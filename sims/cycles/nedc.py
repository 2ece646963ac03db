"""NEDC from its regulation definition: UNECE R83 Annex 4a (= R101), Tables 1 and 2.

Each phase is (operation, duration_s, end_speed_kmh): accelerations, decelerations and
gear-change holds are linear between the listed end speeds.
"""

import numpy as np

# UNECE R83 Annex 4a Table 1: elementary urban cycle ECE-15, 195 s (operation numbers 1..25).
ECE15_PHASES: tuple[tuple[str, float, float], ...] = (
    ("idle", 11, 0), ("accel 1.04", 4, 15), ("steady", 8, 15),
    ("decel -0.69", 2, 10), ("decel clutch disengaged -0.92", 3, 0), ("idle", 21, 0),
    ("accel 0.83", 5, 15), ("gear change", 2, 15), ("accel 0.94", 5, 32), ("steady", 24, 32),
    ("decel -0.75", 8, 10), ("decel clutch disengaged -0.92", 3, 0), ("idle", 21, 0),
    ("accel 0.83", 5, 15), ("gear change", 2, 15), ("accel 0.62", 9, 35),
    ("gear change", 2, 35), ("accel 0.52", 8, 50), ("steady", 12, 50), ("decel -0.52", 8, 35),
    ("steady", 13, 35), ("gear change", 2, 32), ("decel -0.86", 7, 10),
    ("decel clutch disengaged -0.92", 3, 0), ("idle", 7, 0),
)

# UNECE R83 Annex 4a Table 2: extra-urban cycle EUDC, 400 s (operation numbers 1..21).
EUDC_PHASES: tuple[tuple[str, float, float], ...] = (
    ("idle", 20, 0), ("accel 0.83", 5, 15), ("gear change", 2, 15), ("accel 0.62", 9, 35),
    ("gear change", 2, 35), ("accel 0.52", 8, 50), ("gear change", 2, 50),
    ("accel 0.43", 13, 70), ("steady", 50, 70), ("decel -0.69", 8, 50), ("steady", 69, 50),
    ("accel 0.43", 13, 70), ("steady", 50, 70), ("accel 0.24", 35, 100), ("steady", 30, 100),
    ("accel 0.28", 20, 120), ("steady", 10, 120), ("decel -0.69", 16, 80),
    ("decel -1.04", 8, 50), ("decel clutch disengaged -1.39", 10, 0), ("idle", 20, 0),
)


def nedc_breakpoints() -> tuple[np.ndarray, np.ndarray]:
    """Breakpoint times (s) and speeds (km/h) of 4 x ECE-15 + EUDC (1180 s)."""
    phases = ECE15_PHASES * 4 + EUDC_PHASES
    t = np.concatenate(([0.0], np.cumsum([p[1] for p in phases], dtype=float)))
    v = np.array([0.0] + [p[2] for p in phases], dtype=float)
    return t, v
