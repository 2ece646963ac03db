"""JUnit XML for CI: one <testsuite> per session, one <testcase> per acceptance criterion.

A FAILed criterion carries a <failure> with the measured value and the limit; a SKIPped or
NOT_APPLICABLE one a
<skipped>; a session that could not be analysed one <testcase> with an <error>. Names and
messages from files are stripped of the control characters XML 1.0 forbids (`escape.plain_text`).
"""

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from .criteria import FAIL, NOT_APPLICABLE, SKIP, CriterionResult
from .escape import plain_text
from .tables import fmt


@dataclass
class SessionResults:
    """The criteria results of one session, or the error that stopped its analysis."""

    name: str
    results: list[CriterionResult] = field(default_factory=list)
    error: str | None = None
    time_s: float = 0.0


def junit_tree(sessions: list[SessionResults]) -> ET.ElementTree:
    """<testsuites> with one <testsuite> per session."""
    root = ET.Element("testsuites", name="rigval acceptance")
    totals = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
    for s in sessions:
        suite = ET.SubElement(root, "testsuite", name=s.name, time=f"{s.time_s:.3f}")
        counts = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
        if s.error is not None:
            case = ET.SubElement(suite, "testcase", classname=f"rigval.{s.name}", name="analysis")
            ET.SubElement(case, "error", message=s.error, type="AnalysisError").text = s.error
            counts["tests"] += 1
            counts["errors"] += 1
        for r in s.results:
            c = r.criterion
            case = ET.SubElement(suite, "testcase", classname=f"rigval.{s.name}", name=c.name)
            props = ET.SubElement(case, "properties")
            ET.SubElement(props, "property", name="measured", value=fmt(r.measured))
            ET.SubElement(props, "property", name="limit", value=c.limit_text())
            counts["tests"] += 1
            if r.status == FAIL:
                counts["failures"] += 1
                failure = ET.SubElement(
                    case, "failure", message=r.message, type="AcceptanceCriterion"
                )
                failure.text = (
                    f"metric: {c.metric}\nmeasured: {fmt(r.measured)}\n"
                    f"limit: {c.limit_text()}\n{c.description}"
                )
            elif r.status in (SKIP, NOT_APPLICABLE):
                counts["skipped"] += 1
                ET.SubElement(case, "skipped", message=r.message)
        for k, v in counts.items():
            suite.set(k, str(v))
            totals[k] += v
    for k, v in totals.items():
        root.set(k, str(v))
    _strip_controls(root)
    ET.indent(root)
    return ET.ElementTree(root)


def _strip_controls(root: ET.Element) -> None:
    """Every attribute and text of the tree as XML 1.0 can hold it (ElementTree escapes the
    markup characters itself, but writes forbidden control characters as they are)."""
    for el in root.iter():
        for k, v in el.items():
            el.set(k, plain_text(v))
        if el.text:
            el.text = plain_text(el.text)


def write_junit(path: str | Path, sessions: list[SessionResults]) -> Path:
    """Write the JUnit XML file and return its path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    junit_tree(sessions).write(path, encoding="utf-8", xml_declaration=True)
    return path
