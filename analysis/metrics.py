"""Correlation metrics between a reference trace (the rig) and a comparison (the simulation).

Plain error statistics plus the ISO/TS 18571 objective rating (re-exported from
`rigval.analysis.iso18571`). Inputs are equal-length arrays on one raster; non-finite pairs are dropped.
"""

import numpy as np

from rigval.analysis.iso18571 import ISO18571Result, grade, iso18571

__all__ = ["ISO18571Result", "error_metrics", "grade", "iso18571"]


def _finite_pairs(reference: np.ndarray, comparison: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ref = np.asarray(reference, dtype=np.float64)
    cmp_ = np.asarray(comparison, dtype=np.float64)
    if ref.shape != cmp_.shape or ref.ndim != 1:
        raise ValueError(f"traces must be 1-D and equal length, got {ref.shape} and {cmp_.shape}")
    keep = np.isfinite(ref) & np.isfinite(cmp_)
    return ref[keep], cmp_[keep]


def error_metrics(reference: np.ndarray, comparison: np.ndarray) -> dict[str, float]:
    """RMSE, NRMSE (RMSE / range of the reference), MAE, max |error|, bias (mean of
    comparison - reference), Pearson r and R^2 (1 - SS_res/SS_tot about the reference mean).

    Undefined figures (constant reference, no finite pairs) are NaN.
    """
    ref, cmp_ = _finite_pairs(reference, comparison)
    nan = float("nan")
    if ref.size == 0:
        keys = ("rmse", "nrmse", "mae", "max_abs_error", "bias", "pearson_r", "r2")
        return dict.fromkeys(keys, nan) | {"n": 0}
    err = cmp_ - ref
    rmse = float(np.sqrt(np.mean(err**2)))
    span = float(np.ptp(ref))
    ref_c = ref - ref.mean()
    cmp_c = cmp_ - cmp_.mean()
    ss_ref = float(np.sum(ref_c**2))
    ss_cmp = float(np.sum(cmp_c**2))
    if ss_ref > 0 and ss_cmp > 0:
        pearson = float(np.clip(np.sum(ref_c * cmp_c) / np.sqrt(ss_ref * ss_cmp), -1.0, 1.0))
    elif ss_ref == 0 and ss_cmp == 0 and np.array_equal(ref, cmp_):
        pearson = 1.0
    else:
        pearson = nan
    ss_res = float(np.sum(err**2))
    r2 = 1.0 - ss_res / ss_ref if ss_ref > 0 else (1.0 if rmse == 0 else nan)
    return {
        "rmse": rmse,
        "nrmse": rmse / span if span > 0 else (0.0 if rmse == 0 else nan),
        "mae": float(np.mean(np.abs(err))),
        "max_abs_error": float(np.max(np.abs(err))),
        "bias": float(np.mean(err)),
        "pearson_r": pearson,
        "r2": r2,
        "n": int(ref.size),
    }
