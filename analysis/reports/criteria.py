"""Acceptance criteria: load them from TOML and judge a report.json dict PASS/FAIL/SKIP, or
NOT_APPLICABLE when the session lacks what the criterion compares.

A criterion names one value of the report by a dotted path (`j2951.rmsse_kmh`) and one limit
(`max`, `min`, `abs_max`, `between`, `min_grade`); the file format is in docs/reports.md.
What it needs of the session (a simulation, a target trace, gears) follows from its metric
(`NEEDS`) or its `needs` key; the report's `not_applicable` says what the session lacks, and
why: a criterion needing that is NOT_APPLICABLE with the reason, not FAILed.
"""

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from rigval.base.errors import RigvalError
from rigval.base.toml_file import read_toml

PASS, FAIL, SKIP, NOT_APPLICABLE = "PASS", "FAIL", "SKIP", "NOT_APPLICABLE"
JUDGED = (PASS, FAIL)

# What a session may lack (report `not_applicable`: need -> reason), and what each metric
# needs of it: the longest matching dotted prefix wins.
SESSION_NEEDS = ("simulation", "target", "gears")
NEEDS: dict[str, tuple[str, ...]] = {
    "signals": ("simulation",),  # every signal rating is rig against simulation
    "range_vs_sim": ("simulation",),
    "energy.difference_pct": ("simulation",),
    "energy.sim": ("simulation",),
    "shifts": ("gears",),
    "shifts.gear_agreement_pct": ("simulation", "gears"),
    "j2951": ("target",),
    "j2951_repetitions": ("target",),
    "speed_violations": ("target",),
}

# ISO/TS 18571 grades, worst to best (Table 2: poor <= 0.58 < fair <= 0.80 < good <= 0.94 < excellent).
GRADES: tuple[str, ...] = ("poor", "fair", "good", "excellent")

LIMIT_KEYS: tuple[str, ...] = ("max", "min", "abs_max", "between", "min_grade")
_ALLOWED_KEYS = {"name", "metric", "description", "required", "needs", *LIMIT_KEYS}


@dataclass(frozen=True)
class Criterion:
    """One acceptance limit on one report value."""

    name: str
    metric: str
    kind: str  # one of LIMIT_KEYS
    limit: Any  # float, (low, high) or a grade name
    description: str = ""
    required: bool = True
    needs: tuple[str, ...] | None = None  # None: `metric_needs(metric)`

    def session_needs(self) -> tuple[str, ...]:
        """What the session must have for this criterion to be judged."""
        return metric_needs(self.metric) if self.needs is None else self.needs

    def limit_text(self) -> str:
        """The limit as a person reads it, e.g. `<= 1.3` or `>= good`."""
        if self.kind == "max":
            return f"<= {self.limit:g}"
        if self.kind == "min":
            return f">= {self.limit:g}"
        if self.kind == "abs_max":
            return f"|x| <= {self.limit:g}"
        if self.kind == "between":
            return f"{self.limit[0]:g} ... {self.limit[1]:g}"
        return f">= {self.limit}"


@dataclass(frozen=True)
class CriterionResult:
    """The verdict of one criterion on one report: the measured value, PASS/FAIL/SKIP, why."""

    criterion: Criterion
    measured: Any
    status: str
    message: str
    failed_repetitions: tuple[int, ...] = ()  # the cycle repetitions that violate the limit

    def to_dict(self) -> dict[str, Any]:
        c = self.criterion
        return {
            "name": c.name,
            "metric": c.metric,
            "limit": c.limit_text(),
            "measured": self.measured,
            "status": self.status,
            "message": self.message,
            "description": c.description,
            "failed_repetitions": list(self.failed_repetitions),
        }


DEFAULT_CRITERIA_FILE = "default_criteria.toml"


def load_criteria(path: str | Path | None = None) -> list[Criterion]:
    """Read criteria from a TOML file (None: the defaults shipped with rigval).

    Raises RigvalError naming the file and the offending key for anything malformed.
    """
    if path is None:
        text = resources.files(__package__).joinpath(DEFAULT_CRITERIA_FILE).read_text("utf-8")
        return parse_criteria(tomllib.loads(text), f"<rigval>/{DEFAULT_CRITERIA_FILE}")
    return parse_criteria(read_toml(path, "criteria file"), str(path))


def parse_criteria(doc: dict[str, Any], where: str = "<criteria>") -> list[Criterion]:
    """Validate a parsed criteria document (`[[criterion]]` tables) into Criterion objects."""
    extra = set(doc) - {"criterion"}
    if extra:
        raise RigvalError(
            f"{where}: unknown top-level key {sorted(extra)[0]!r} (expected [[criterion]])"
        )
    entries = doc.get("criterion")
    if not isinstance(entries, list) or not entries:
        raise RigvalError(f"{where}: no [[criterion]] tables")
    criteria: list[Criterion] = []
    seen: set[str] = set()
    for i, entry in enumerate(entries):
        criterion = _parse_one(entry, f"{where}: criterion[{i}]")
        if criterion.name in seen:
            raise RigvalError(f"{where}: criterion[{i}].name: duplicate name {criterion.name!r}")
        seen.add(criterion.name)
        criteria.append(criterion)
    return criteria


def _parse_one(entry: dict[str, Any], where: str) -> Criterion:
    if not isinstance(entry, dict):
        raise RigvalError(f"{where}: must be a table, got {entry!r}")
    unknown = set(entry) - _ALLOWED_KEYS
    if unknown:
        raise RigvalError(f"{where}: unknown key {sorted(unknown)[0]!r}")
    for key in ("name", "metric"):
        if not isinstance(entry.get(key), str) or not entry[key].strip():
            raise RigvalError(f"{where}.{key}: missing or not a non-empty string")
    name, metric = entry["name"], entry["metric"]
    if any(not part for part in metric.split(".")):
        raise RigvalError(f"{where}.metric: bad dotted path {metric!r}")
    kinds = [k for k in LIMIT_KEYS if k in entry]
    if len(kinds) != 1:
        raise RigvalError(
            f"{where} ({name!r}): needs exactly one of {', '.join(LIMIT_KEYS)}, got {kinds or 'none'}"
        )
    kind = kinds[0]
    limit = entry[kind]
    if kind == "min_grade":
        if limit not in GRADES:
            raise RigvalError(f"{where}.min_grade: {limit!r} is not one of {', '.join(GRADES)}")
    elif kind == "between":
        if (
            not isinstance(limit, list)
            or len(limit) != 2
            or not all(_is_number(v) for v in limit)
            or limit[0] > limit[1]
        ):
            raise RigvalError(
                f"{where}.between: needs [low, high] numbers with low <= high, got {limit!r}"
            )
        limit = (float(limit[0]), float(limit[1]))
    else:
        if not _is_number(limit):
            raise RigvalError(f"{where}.{kind}: needs a number, got {limit!r}")
        limit = float(limit)
        if kind == "abs_max" and limit < 0:
            raise RigvalError(f"{where}.abs_max: must be >= 0, got {limit:g}")
    description = entry.get("description", "")
    if not isinstance(description, str):
        raise RigvalError(f"{where}.description: needs a string")
    required = entry.get("required", True)
    if not isinstance(required, bool):
        raise RigvalError(f"{where}.required: needs true or false, got {required!r}")
    needs = entry.get("needs")
    if needs is not None and (not isinstance(needs, list)
                              or any(n not in SESSION_NEEDS for n in needs)):
        raise RigvalError(f"{where}.needs: a list of {', '.join(SESSION_NEEDS)}, got {needs!r}")
    return Criterion(name, metric, kind, limit, description, required,
                     None if needs is None else tuple(needs))


def metric_needs(metric: str) -> tuple[str, ...]:
    """What a metric needs of the session (`NEEDS`, longest dotted prefix; none by default)."""
    parts = metric.split(".")
    for n in range(len(parts), 0, -1):
        found = NEEDS.get(".".join(parts[:n]))
        if found is not None:
            return found
    return ()


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def lookup(report: dict[str, Any], metric: str) -> Any:
    """The value at a dotted path of the report (a list counts as its length); KeyError if absent."""
    value: Any = report
    for part in metric.split("."):
        if not isinstance(value, dict) or part not in value:
            raise KeyError(metric)
        value = value[part]
    if isinstance(value, list | tuple):
        return len(value)
    return value


def evaluate(report: dict[str, Any], criteria: list[Criterion]) -> list[CriterionResult]:
    """Judge every criterion against the report, and against each cycle repetition of a
    session of several (`segments`) that carries the metric (see `judge_repetitions`)."""
    return [judge_repetitions(report, judge(report, c)) for c in criteria]


def judge_repetitions(report: dict[str, Any], session: CriterionResult) -> CriterionResult:
    """The session's result, FAILed (with the repetitions named) when a repetition's own
    value of the metric violates the limit; repetitions without the value are not judged."""
    reps = report.get("segments") or []
    if len(reps) < 2 or session.status in (SKIP, NOT_APPLICABLE):
        return session
    c = session.criterion
    failed = []
    for rep in reps:
        try:
            lookup(rep, c.metric)
        except KeyError:
            continue
        result = judge(rep, c)
        if result.status == FAIL and result.measured is not None:
            failed.append((int(rep.get("repetition", len(failed) + 1)), result.measured))
    if not failed:
        return session
    named = ", ".join(f"{k} ({v:.4g})" if _is_number(v) else f"{k} ({v})" for k, v in failed)
    word = "repetition" if len(failed) == 1 else "repetitions"
    message = f"{session.message}; {word} {named} of {len(reps)} violate {c.limit_text()}"
    return CriterionResult(c, session.measured, FAIL, message, tuple(k for k, _ in failed))


def judge(report: dict[str, Any], c: Criterion) -> CriterionResult:
    """PASS/FAIL one criterion; NOT_APPLICABLE when the session lacks what it needs (the
    report's `not_applicable`); a missing or non-finite value FAILs (SKIPs if not required)."""
    lacks = report.get("not_applicable") or {}
    reasons = list(dict.fromkeys(lacks[n] for n in c.session_needs() if n in lacks))
    if reasons:
        return CriterionResult(c, None, NOT_APPLICABLE, "; ".join(reasons))
    try:
        value = lookup(report, c.metric)
    except KeyError:
        value = None
    missing = value is None or (isinstance(value, float) and not math.isfinite(value))
    if missing:
        status = FAIL if c.required else SKIP
        return CriterionResult(c, None, status, f"{c.metric} not available in the report")
    if c.kind == "min_grade":
        if value not in GRADES:
            return CriterionResult(
                c, value, FAIL, f"{c.metric} = {value!r} is not an ISO 18571 grade"
            )
        ok = GRADES.index(value) >= GRADES.index(c.limit)
        shown = str(value)
    else:
        if not _is_number(value):
            return CriterionResult(c, value, FAIL, f"{c.metric} = {value!r} is not a number")
        value = float(value)
        ok = {
            "max": lambda v: v <= c.limit,
            "min": lambda v: v >= c.limit,
            "abs_max": lambda v: abs(v) <= c.limit,
            "between": lambda v: c.limit[0] <= v <= c.limit[1],
        }[c.kind](value)
        shown = f"{value:.4g}"
    verb = "meets" if ok else "violates"
    return CriterionResult(
        c, value, PASS if ok else FAIL, f"{c.metric} = {shown} {verb} {c.limit_text()}"
    )


def verdict(results: list[CriterionResult]) -> str:
    """PASS when no criterion FAILed and at least one was judged: a session of which no
    criterion could be judged has not passed."""
    passed = any(r.status == PASS for r in results)
    return FAIL if any(r.status == FAIL for r in results) or not passed else PASS


def verdict_text(results: list[CriterionResult]) -> str:
    """The verdict and what it rests on, e.g. "PASS: 6 criteria judged, 5 not applicable:
    no simulation" (the reasons of the criteria not applicable, each once)."""
    judged = sum(r.status in JUDGED for r in results)
    text = f"{verdict(results)}: {judged} criteri{'on' if judged == 1 else 'a'} judged"
    if not judged:
        text = f"{verdict(results)}: no criterion judged"
    skipped = sum(r.status == SKIP for r in results)
    if skipped:
        text += f", {skipped} skipped"
    na = [r for r in results if r.status == NOT_APPLICABLE]
    if na:
        reasons = dict.fromkeys(why for r in na for why in r.message.split("; "))
        text += f", {len(na)} not applicable: {'; '.join(reasons)}"
    return text
