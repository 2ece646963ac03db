"""Text from files stays data in every report: hostile metadata, names, criteria and warnings
through the real renderers (report.md, report.html, JUnit XML, the Rerun text panels and the
batch summary), and a property test of report.md's tables."""

import re
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rerun.chunk import RrdReader

from rigval.analysis.batch import error_outcome, process_recording
from rigval.analysis.batch_summary import write_summary
from rigval.analysis.reports import write_reports
from rigval.analysis.reports.escape import html_href, markdown_text
from rigval.analysis.reports.junit_report import SessionResults, write_junit
from rigval.analysis.reports.markdown_report import render_markdown
from rigval.analysis.reports.recording_rrd import write_recording_rrd

from ..synthetic_recording import LAYOUT, write_synthetic_recording
from .hostile import (
    HOSTILE,
    HOSTILE_KEY,
    SESSION,
    SIGNAL,
    HtmlPage,
    hostile_criteria,
    hostile_result,
    md_decode,
    md_syntax,
    md_tables,
    shown_in_markdown,
    without_controls,
)

# Every tag report.html and summary.html are made of: anything else came from a value.
PAGE_TAGS = {
    "html", "head", "meta", "title", "style", "body", "div", "h1", "h2", "h3", "p", "table",
    "thead", "tbody", "tr", "th", "td", "figure", "ul", "li", "details", "summary", "a",
    "svg", "g", "path", "rect", "text",  # the inline SVG figures (svg_chart)
}  # fmt: skip
# Characters Markdown may read as syntax (`_` only outside a word, checked apart).
MD_SYNTAX = set("<>&`[]|*~#$\\")
NON_WORD_UNDERSCORE = re.compile(r"(?<![A-Za-z0-9])_|_(?![A-Za-z0-9])")
BLOCK_MARKER = re.compile(r"\s*([-+*>#=]|\d+[.)])(\s|$)")


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    """(result, outcome, report dir) of write_reports on hostile text, with a hostile criteria TOML."""
    out = tmp_path_factory.mktemp("hostile")
    result = hostile_result()
    outcome = write_reports(
        result, out / "reports", hostile_criteria(out), junit_path=out / "junit.xml"
    )
    return result, outcome, out / "reports"


def _assert_cells_are_data(cell: str) -> None:
    syntax = md_syntax(cell)
    assert not set(syntax) & MD_SYNTAX, cell
    assert not NON_WORD_UNDERSCORE.search(syntax), cell


def _page_of_data(path) -> HtmlPage:
    """The parsed page, after checking no value added a tag, an event handler, a control
    character or a table cell."""
    page = path.read_bytes().decode("utf-8")  # as written: CR kept
    assert "<script" not in page.lower()
    # every <svg> is a figure's own (a value's "<svg onload=..." stays text)
    assert page.count("<svg") == page.count('<svg xmlns="http://www.w3.org/2000/svg" ') == (
        page.count("<figure "))
    assert "\x00" not in page and "\x1b" not in page
    parsed = HtmlPage(page)
    assert set(parsed.tags) <= PAGE_TAGS
    assert not [name for name, _ in parsed.attrs if name.startswith("on")]
    for rows in parsed.tables.values():
        assert {len(r) for r in rows} == {len(rows[0])}
    return parsed


def _shown_rows(items) -> list[list[str]]:
    return [[shown_in_markdown(str(k)), shown_in_markdown(str(v))] for k, v in items]


def test_markdown_keeps_hostile_text_as_data(hostile):
    result, outcome, out = hostile
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "<" not in md  # no raw HTML at all: every `<` of a value became `&lt;`
    assert "\x00" not in md and "\x1b" not in md
    tables = md_tables(md)
    for table in tables:
        assert {len(row) for row in table} == {len(table[0])}, table[0]
        for row in table:
            for cell in row:
                _assert_cells_are_data(cell)
    (session,) = [t for t in tables if t[0] == ["field", "value"]]
    meta = result.report["metadata"]
    assert [[md_decode(c) for c in row] for row in session[1:]] == _shown_rows(meta.items())
    (criteria,) = [t for t in tables if t[0][0] == "criterion"]
    names = [shown_in_markdown(r.criterion.name) for r in outcome.results]
    assert [md_decode(row[0]) for row in criteria[1:]] == names
    assert md_decode(criteria[3][5]) == "no.such|<b>x</b> not available in the report"
    (signals,) = [t for t in tables if t[0][0] == "signal"]
    assert md_decode(signals[-1][0]) == shown_in_markdown(SIGNAL)
    lines = md.splitlines()
    assert md_decode(lines[0]) == f"# rigval report: {shown_in_markdown(SESSION)}"
    assert all(line.startswith("## ") for line in lines[1:] if line.startswith("#"))
    assert md_decode(lines[4]) == "FAIL: 3 criteria judged"
    assert md_decode(lines[6]) == "Failed criteria: <script>crit</script>|fails, missing row."
    items = md.split("## Warnings\n\n")[1].split("\n\n")[0].splitlines()
    assert [md_decode(i) for i in items] == [f"- {shown_in_markdown(w)}" for w in HOSTILE]
    for item in items:
        assert not BLOCK_MARKER.match(md_syntax(item[2:])), item  # no nested list or heading
        _assert_cells_are_data(item[2:])


def test_html_keeps_hostile_text_as_data(hostile):
    result, _, out = hostile
    parsed = _page_of_data(out / "report.html")
    meta = result.report["metadata"]
    expected = [[without_controls(k), without_controls(v)] for k, v in meta.items()]
    assert parsed.tables["metadata"][1:] == expected
    assert parsed.tables["signals"][-1][0] == SIGNAL


def test_junit_holds_hostile_text(hostile):
    _, outcome, out = hostile
    root = ET.parse(out.parent / "junit.xml").getroot()
    (suite,) = root.findall("testsuite")
    assert suite.get("name") == SESSION and suite.get("failures") == "2"
    cases = suite.findall("testcase")
    assert [c.get("name") for c in cases] == [
        "<script>crit</script>|fails",
        "[ok](javascript:alert(1))",
        "missing\nrow",
    ]
    failure = cases[0].find("failure")
    assert failure.text.endswith("desc `x` <svg onload=alert(1)> & more")
    assert cases[2].find("failure").get("message") == "no.such|<b>x</b> not available in the report"


def test_junit_strips_what_xml_forbids(tmp_path):
    message = "bad \x00\x1b[31m<b>&\"'\x0c\ud800\ufffe end\ttab\nline"
    path = write_junit(tmp_path / "j.xml", [SessionResults("s\x07<x>", error=message)])
    root = ET.parse(path).getroot()  # would raise on a raw \x00 or fail to encode \ud800
    assert root.find("testsuite").get("name") == "s<x>"
    error = root.find("testsuite/testcase/error")
    assert error.get("message") == "bad [31m<b>&\"' end\ttab\nline"
    assert error.text == "bad [31m<b>&\"' end\ttab\nline"


def _text_document(rrd, entity: str) -> tuple[str, str]:
    """(text, media type) of the TextDocument logged at `entity`."""
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path == entity:
            d = chunk.to_record_batch().to_pydict()
            return d["TextDocument:text"][0][0], d["TextDocument:media_type"][0][0]
    raise AssertionError(f"no {entity} in {rrd}")


def test_rerun_metrics_panel_is_the_escaped_markdown(hostile):
    _, outcome, out = hostile
    text, media_type = _text_document(outcome.paths["rrd"], "/metrics")
    assert media_type == "text/markdown"
    assert text == (out / "report.md").read_text(encoding="utf-8")
    assert "<" not in text


def test_rerun_recording_panel_keeps_hostile_metadata_as_data(tmp_path):
    t = np.arange(20) * 0.1
    columns = {c for layout in LAYOUT.values() for c in layout.values()} | {"soc_pct"}
    frame = pd.DataFrame({"time_s": t} | {c: np.full(t.size, 1.0) for c in columns})
    meta = {f"key{i}": v for i, v in enumerate(HOSTILE)} | {HOSTILE_KEY: "value"}
    recording = write_synthetic_recording(tmp_path / f"{SESSION}.mcap", frame, metadata=meta)
    rrd, names = write_recording_rrd(recording, tmp_path / "view.rrd")
    assert "vehicle_speed_kmh" in names
    text, media_type = _text_document(rrd, "/session")
    assert media_type == "text/markdown" and "<" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert md_decode(lines[0]) == f"# {shown_in_markdown(SESSION)}.mcap"
    items = [line for line in lines if line.startswith("- **")]
    expected = {f"- **{k}**: {v}" for k, v in _shown_rows(meta.items())}
    assert {md_decode(i) for i in items} == expected
    for item in items:
        key, value = re.fullmatch(r"- \*\*(.*?)\*\*: (.*)", item).groups()
        _assert_cells_are_data(key)
        _assert_cells_are_data(value)


def test_batch_summary_keeps_hostile_text_as_data(tmp_path):
    recording = tmp_path / f"{HOSTILE[1]}.mcap"
    recording.write_bytes(b"")
    out = tmp_path / "out"
    good = process_recording(
        recording, "run", out, hostile_criteria(tmp_path), analyze=lambda _: hostile_result()
    )
    broken = error_outcome("bad", recording, f"ValueError: {HOSTILE[0]} {HOSTILE[6]}")
    paths = write_summary([good, broken], out, junit_path=out / "junit.xml")
    parsed = _page_of_data(paths["html"])
    assert ("href", "run/report.html") in parsed.attrs
    header, *rows = parsed.tables["summary"]
    good_row, broken_row = (dict(zip(header, r, strict=True)) for r in rows)
    assert good_row["cycle"] == HOSTILE[0] and good_row["schedule"] == HOSTILE[1]
    assert good_row["recording"] == str(recording)
    assert good_row["failed_criteria"] == "<script>crit</script>|fails, missing\nrow"
    assert f"grade.{SIGNAL}" in header
    assert broken_row["error"] == f"ValueError: {HOSTILE[0]} ctl[2Jend"
    suites = ET.parse(paths["junit"]).getroot().findall("testsuite")
    assert suites[1].find("testcase/error").get("message") == broken_row["error"]


@pytest.mark.parametrize(
    ("value", "markdown"),
    [
        ("- item", "\\- item"),
        ("+ item", "\\+ item"),
        ("---", "\\---"),
        ("1. first", "1\\. first"),
        ("# title", "\\# title"),
        ("-5.45", "-5.45"),  # numbers stay as they are
        ("1.5", "1.5"),
        ("vehicle_speed_kmh", "vehicle_speed_kmh"),  # an in-word `_` is no emphasis
        ("_em_", "\\_em\\_"),
        ("<= 1.3", "&lt;= 1.3"),
        ("a\r\nb", "a b"),
    ],
)
def test_markdown_text(value, markdown):
    assert markdown_text(value) == markdown


def test_html_href_cannot_become_a_scheme():
    assert html_href("javascript:alert(1)") == "javascript%3Aalert%281%29"
    assert html_href('run "1"/x&y') == "run%20%221%22/x%26y"


# Text rich in what Markdown reads as syntax, plus any other character.
TEXT = st.text(
    st.one_of(
        st.characters(), st.sampled_from(list("<>&|`[]()*_~#$\\-+=.!:1 \t\n\r\x00\x1b\u2028"))
    ),
    max_size=30,
)
METADATA = st.dictionaries(TEXT, TEXT, max_size=6)


def _check_metadata_rows(meta: dict[str, str]) -> None:
    """report.md of `meta`: one two-column row per entry, no raw `<`, each cell the value."""
    md = render_markdown({"metadata": meta, "warnings": list(meta.values())}, [], "PASS")
    assert "<" not in md
    tables = md_tables(md)
    assert len(tables) == (1 if meta else 0)
    if not meta:
        return
    (rows,) = tables
    assert rows[0] == ["field", "value"] and {len(r) for r in rows} == {2}
    assert [[md_decode(c) for c in row] for row in rows[1:]] == _shown_rows(meta.items())
    items = md.split("## Warnings\n\n")[1].split("\n\n")[0].splitlines()
    assert len(items) == len(meta)


@settings(max_examples=100, deadline=None)
@given(METADATA)
def test_markdown_metadata_rows_property(meta):
    _check_metadata_rows(meta)


@pytest.mark.fuzz
@settings(max_examples=5000, deadline=None)
@given(METADATA)
def test_markdown_metadata_rows_property_many(meta):
    _check_metadata_rows(meta)
