"""Rig-vs-simulation ratings per signal: error metrics over the whole test and ISO/TS 18571
per repetition (its cost grows faster than the length), the report's `signals` section."""

import numpy as np
import pandas as pd

from rigval.analysis.metrics import error_metrics, grade, iso18571

# Signal pairs rated rig vs sim.
RATED_SIGNALS = (
    "vehicle_speed_kmh",
    "motor_speed_rpm",
    "motor_torque_nm",
    "dc_current_a",
    "dc_voltage_v",
    "dc_power_kw",
    "soc_pct",
)
ISO_SCORES = ("corridor", "phase", "magnitude", "slope", "overall")


def _iso18571_rating(t: np.ndarray, rig: np.ndarray, sim: np.ndarray) -> dict:
    """ISO/TS 18571 of the finite samples as one raster (gaps closed up, not interpolated)."""
    keep = np.isfinite(rig) & np.isfinite(sim)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    tt = np.arange(int(keep.sum())) * dt
    return iso18571(tt, rig[keep], sim[keep]).to_dict()


def _iso18571_mean(ratings: list[dict]) -> dict:
    """Mean of each ISO/TS 18571 score over the repetitions, graded by the mean overall."""
    mean = {k: float(np.mean([r[k] for r in ratings])) for k in ISO_SCORES}
    return {**mean, "grade": grade(mean["overall"])}


def _rated(name: str, t: np.ndarray, rig: np.ndarray, sim: np.ndarray, slices: list[slice],
           warnings: list[str]) -> tuple[dict, list[dict]]:
    """One signal's session entry and its entry per repetition."""
    entry = error_metrics(rig, sim)
    ratings, per_rep = [], []
    for k, sl in enumerate(slices):
        rep = error_metrics(rig[sl], sim[sl]) if len(slices) > 1 else dict(entry)
        try:
            rep["iso18571"] = _iso18571_rating(t[sl], rig[sl], sim[sl])
            ratings.append(rep["iso18571"])
        except ValueError as exc:
            rep["iso18571"] = None
            where = f" in repetition {k + 1}" if len(slices) > 1 else ""
            warnings.append(f"{name}: ISO/TS 18571 not rated{where} ({exc})")
        per_rep.append(rep)
    entry["iso18571"] = min(ratings, key=lambda r: r["overall"]) if ratings else None
    entry["iso18571_mean"] = _iso18571_mean(ratings) if ratings else None
    return entry, per_rep


def signal_metrics(
    aligned: pd.DataFrame, warnings: list[str], slices: list[slice] | None = None
) -> tuple[dict[str, dict], list[dict[str, dict]]]:
    """Error metrics over the whole trace and ISO/TS 18571 per repetition (`slices`, default
    one: the whole trace) per rated signal present as rig.S and sim.S: the session's entries
    (`iso18571` the worst repetition's, `iso18571_mean` the mean) and each repetition's."""
    slices = slices or [slice(None)]
    out: dict[str, dict] = {}
    per_rep: list[dict[str, dict]] = [{} for _ in slices]
    t = aligned["time_s"].to_numpy()
    for name in RATED_SIGNALS:
        rig_col, sim_col = f"rig.{name}", f"sim.{name}"
        if rig_col not in aligned or sim_col not in aligned:
            side = "rig" if rig_col not in aligned else "simulation"
            warnings.append(f"{name}: not in the {side} trace, not rated")
            continue
        rig = aligned[rig_col].to_numpy(dtype=np.float64)
        sim = aligned[sim_col].to_numpy(dtype=np.float64)
        out[name], reps = _rated(name, t, rig, sim, slices, warnings)
        for k, rep in enumerate(reps):
            per_rep[k][name] = rep
    return out, per_rep


def signals_section(
    aligned: pd.DataFrame, has_sim: bool, slices: list[slice], warnings: list[str],
    covered: list[bool],
) -> tuple[dict, list[dict]]:
    """Rig-vs-simulation metrics per rated signal, for the session and per repetition the
    simulation covers (the others get none); empty without a simulation."""
    if not has_sim:
        warnings.append("no simulation: signals, shifts and alignment not compared")
        return {}, [{} for _ in slices]
    if all(covered):
        return signal_metrics(aligned, warnings, slices)
    rated = [sl for sl, ok in zip(slices, covered, strict=True) if ok]
    session, per_rep = signal_metrics(aligned, warnings, rated or None)
    reps = iter(per_rep if rated else [])
    return session, [next(reps) if ok else {} for ok in covered]
