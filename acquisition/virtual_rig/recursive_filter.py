"""The rig's recursive (IIR) filters, compiled: `scipy.signal.lfilter`'s direct form II
transposed, operation for operation, so the outputs are lfilter's bit for bit (tests check
it) without importing scipy.signal (~1 s) into the rig's run.

y[n] = z[0] + b[0] x[n]; z[i] = z[i+1] + b[i+1] x[n] - a[i+1] y[n]; the last z without
z[i+1]: the order and the zero terms (0 x of a padded b) as lfilter's C loop has them.
"""

import numpy as np
from numba import njit


@njit(cache=True)
def _df2t(b, a, x, z):
    """The filter of normalised `b`, `a` of one length (2 or more) over `x` from state `z`
    (updated in place); the outputs."""
    y = np.empty(x.shape[0])
    m = b.shape[0]
    for k in range(x.shape[0]):
        xk = x[k]
        yk = z[0] + b[0] * xk
        for i in range(m - 2):
            z[i] = z[i + 1] + xk * b[i + 1] - yk * a[i + 1]
        z[m - 2] = xk * b[m - 1] - yk * a[m - 1]
        y[k] = yk
    return y


def lfilter(b, a, x: np.ndarray, zi: np.ndarray | None = None
            ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """`scipy.signal.lfilter(b, a, x[, zi])` of a recursive filter (2 or more `a`, a[0] not
    0) on a 1-D float signal: the outputs, and with `zi` (the state, length
    max(len(a), len(b)) - 1) also the final state, as scipy's. (scipy runs a filter of one
    `a` as a convolution, in another order: not this.)"""
    b, a = np.asarray(b, np.float64), np.asarray(a, np.float64)
    if a.size < 2 or a[0] == 0.0:
        raise ValueError(f"lfilter: a recursive filter needs a[0] != 0 and 2 or more a, got {a}")
    m = max(b.size, a.size)
    b = np.concatenate([b, np.zeros(m - b.size)]) / a[0]
    a = np.concatenate([a, np.zeros(m - a.size)]) / a[0]
    z = np.zeros(m - 1) if zi is None else np.array(zi, np.float64).reshape(m - 1)
    y = _df2t(b, a, np.ascontiguousarray(x, np.float64), z)
    return y if zi is None else (y, z)
