"""Hostile text as it may come from recordings, rig profiles and criteria files, and readers
of the rendered Markdown and HTML that check it stayed data (test helpers)."""

import re
from html.parser import HTMLParser
from pathlib import Path

import tomli_w

from rigval.analysis.reports import load_criteria

from .fake_result import make_result

HOSTILE: tuple[str, ...] = (
    "<script>alert(1)</script>",
    '"><svg onload=alert(1)>',
    "a|b",
    "first line\nsecond | line\r\nthird",
    "``code`` and `tick`",
    "[x](javascript:alert(1))",
    "ctl\x00\x1b[2J\x07end",
    "# not a heading",
    "- not a list",
    "&lt;b&gt; & <b>bold</b> **strong** _em_ ~~gone~~ $x$",
    "back\\slash\\|pipe\\",
)
HOSTILE_KEY = "<svg onload=alert(2)>|key"
SESSION = "<img src=x onerror=alert(1)>|run"
SIGNAL = "sig|<svg onload=alert(3)>"


def _allowed(ch: str) -> bool:
    """XML 1.0's Char production, less DEL and the C1 controls."""
    c = ord(ch)
    if c < 0x20:
        return ch in "\t\n\r"
    return not (0x7F <= c <= 0x9F or 0xD800 <= c <= 0xDFFF or c in (0xFFFE, 0xFFFF))


def without_controls(text: str) -> str:
    return "".join(ch for ch in text if _allowed(ch))


def shown_in_markdown(text: str) -> str:
    """What a Markdown reader should see: no controls, line breaks as spaces, cell-trimmed."""
    return re.sub("\r\n?|\n|\u2028|\u2029", " ", without_controls(text)).strip()


def hostile_criteria(folder: Path) -> list:
    """A user criteria TOML with hostile names, metric and description, read by load_criteria."""
    doc = {
        "criterion": [
            {
                "name": "<script>crit</script>|fails\x00",
                "metric": "j2951.rmsse_kmh",
                "max": 0.1,
                "description": "desc `x` <svg onload=alert(1)>\x1b & more",
            },
            {"name": "[ok](javascript:alert(1))", "metric": "j2951.rmsse_kmh", "max": 100.0},
            {"name": "missing\nrow", "metric": "no.such|<b>x</b>", "max": 1.0},
        ]
    }
    path = folder / "hostile-criteria.toml"
    path.write_text(tomli_w.dumps(doc), encoding="utf-8")
    return load_criteria(path)


def hostile_result():
    """The fake analysis result with every file-borne string replaced by hostile text."""
    result = make_result(60.0, session=SESSION)
    report = result.report
    report["metadata"] = {f"key{i}": v for i, v in enumerate(HOSTILE)} | {HOSTILE_KEY: "value"}
    report["cycle"], report["schedule"] = HOSTILE[0], HOSTILE[1]
    report["warnings"] = list(HOSTILE)
    report["signals"][SIGNAL] = report["signals"]["soc_pct"]
    report["energy"]["bus <b>can|0</b>"] = {"frames": 3}
    return result


def md_cells(line: str) -> list[str]:
    """A GFM table row's cells: split at every `|` not preceded by a backslash, trimmed."""
    return [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]


def md_tables(md: str) -> list[list[list[str]]]:
    """Every table of a Markdown text as rows of cells (the delimiter row left out)."""
    tables, current = [], None
    for line in md.splitlines():
        if line.startswith("|"):
            if current is None:
                current = []
                tables.append(current)
            if not re.fullmatch(r"\|(---\|)+", line):
                current.append(md_cells(line))
        else:
            current = None
    return tables


_MD_ESCAPE = re.compile(r"\\([!-/:-@\[-`{-~])|&(amp|lt|gt);")


def md_decode(text: str) -> str:
    """The text CommonMark shows for inline text holding only backslash escapes and entities."""
    return _MD_ESCAPE.sub(lambda m: m[1] or {"amp": "&", "lt": "<", "gt": ">"}[m[2]], text)


def md_syntax(text: str) -> str:
    """What is left of a Markdown text once its escapes and entities are taken out: the
    characters a renderer may read as syntax."""
    return _MD_ESCAPE.sub("", text)


class HtmlPage(HTMLParser):
    """Tags, attributes and table cell texts (entities decoded) of an HTML page."""

    def __init__(self, page: str):
        super().__init__(convert_charrefs=True)
        self.tags: list[str] = []
        self.attrs: list[tuple[str, str | None]] = []
        self.tables: dict[str | None, list[list[str]]] = {}
        self._table: list[list[str]] | None = None
        self._cell: list[str] | None = None
        self.feed(page)
        self.close()

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.attrs += attrs
        if tag == "table":
            self._table = self.tables.setdefault(dict(attrs).get("id"), [])
        elif tag == "tr" and self._table is not None:
            self._table.append([])
        elif tag in ("td", "th") and self._table is not None:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._table[-1].append("".join(self._cell))
            self._cell = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
