"""Physical conversion constants shared by the simulator, the virtual rig and the analysis."""

import math

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)  # 1 rev = 2*pi rad, 1 min = 60 s (SI brochure, angle/time)
KMH_PER_MPS = 3.6  # 1 km/h = 1000 m / 3600 s (SI brochure, non-SI units accepted for use)
