"""The limits `compare` holds each signal to: per signal (or `"*"` for the rest) a table
of metric -> limit, checked and normalised here; one-line RigvalError for a bad one."""

import math
from collections.abc import Mapping
from dataclasses import dataclass

from rigval.analysis.iso18571 import GRADES
from rigval.base.errors import RigvalError

GRADE_NAMES = [name for _, name in GRADES] + ["poor"]
METRICS = ("max_abs_error", "rmse", "iso18571", "shifts", "count")
DEFAULT = {"max_abs_error": {"abs": 0.0, "rel": 0.0}}  # exact: the reference is a capture
SHIFT_MATCH_WINDOW_S = 5.0  # shifts further apart than this are not the same shift


@dataclass(frozen=True)
class Limit:
    """One metric's limit: `abs`/`rel` tolerance (max_abs_error, count: |a - r| <= abs +
    rel * |r|), `max` (rmse), `min` rating or grade (iso18571), `timing_s` (shifts)."""

    metric: str
    abs: float = 0.0
    rel: float = 0.0
    max: float = math.inf
    min: "float | str" = 0.0
    timing_s: float = 0.0

    def text(self) -> str:
        """The limit as a person reads it."""
        return _LIMIT_TEXT[self.metric](self)


def _tolerance_text(limit: Limit) -> str:
    rel = f" + {limit.rel:g} x |reference|" if limit.rel else ""
    return f"|actual - reference| <= {limit.abs:g}{rel}"


_LIMIT_TEXT = {
    "max_abs_error": _tolerance_text,
    "count": _tolerance_text,
    "rmse": lambda limit: f"rmse <= {limit.max:g}",
    "iso18571": lambda limit: (f"ISO 18571 {'grade' if isinstance(limit.min, str) else 'rating'}"
                               f" >= {limit.min}"),
    "shifts": lambda limit: f"every shift matched within {limit.timing_s:g} s, counts equal",
}


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) \
            or value < 0:
        raise RigvalError(f"{where}: must be a number >= 0, got {value!r}")
    return float(value)


def parse_limit(metric: str, spec, where: str) -> Limit:
    """One metric's limit from its spec: a number or a small table (see Limit)."""
    where = f"{where}.{metric}"
    if metric in ("max_abs_error", "count"):
        if isinstance(spec, Mapping):
            unknown = set(spec) - {"abs", "rel"}
            if unknown:
                raise RigvalError(f"{where}: unknown key {sorted(unknown)[0]!r} (abs, rel)")
            return Limit(metric, abs=_number(spec.get("abs", 0.0), f"{where}.abs"),
                         rel=_number(spec.get("rel", 0.0), f"{where}.rel"))
        return Limit(metric, abs=_number(spec, where))
    if metric == "rmse":
        return Limit(metric, max=_number(spec, where))
    if metric == "iso18571":
        if isinstance(spec, str):
            if spec not in GRADE_NAMES:
                raise RigvalError(f"{where}: grade {spec!r} is none of {', '.join(GRADE_NAMES)}")
            return Limit(metric, min=spec)
        return Limit(metric, min=_number(spec, where))
    if metric == "shifts":
        if isinstance(spec, Mapping):
            spec = spec.get("timing_s", 0.0)
        return Limit(metric, timing_s=_number(spec, where))
    raise RigvalError(f"{where}: unknown metric (choose {', '.join(METRICS)})")


def limits_for(criteria: Mapping | None, signals: list[str]) -> dict[str, list[Limit]]:
    """Each signal's limits: `criteria` maps signal (or "*") -> {metric: limit}, or is one
    {metric: limit} for every signal; default: exact values."""
    if criteria is None:
        criteria = {"*": DEFAULT}
    elif criteria and all(key in METRICS for key in criteria):
        criteria = {"*": criteria}
    unknown = [k for k in criteria if k != "*" and k not in signals]
    if unknown:
        raise RigvalError(f"criteria: {unknown[0]!r} is not a compared signal "
                          f"({', '.join(signals)})")
    out = {}
    for name in signals:
        spec = criteria.get(name, criteria.get("*", DEFAULT))
        if not isinstance(spec, Mapping) or not spec:
            raise RigvalError(f"criteria.{name}: must be a table of metric -> limit")
        out[name] = [parse_limit(metric, value, f"criteria.{name}")
                     for metric, value in spec.items()]
    return out
