"""The compiled (numba) code one analysis runs, loaded ahead of its use."""

import numpy as np


def load_compiled() -> None:
    """Load the simulator's step loop and ISO 18571's kernels from numba's cache now (its
    set-up, ~0.7 s, is paid once per process): a worker forked to analyse does this while
    its caller still reads the recording."""
    from rigval.analysis.iso18571 import iso18571
    from rigval.sims.simulate import load_compiled as load_step_loop

    load_step_loop()
    t = np.arange(50) * 0.1
    iso18571(t, np.sin(t), np.sin(t + 0.1))
