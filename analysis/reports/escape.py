"""Text from recordings, rig profiles, criteria files and the command line is data, never markup.

One helper per output syntax, used by every renderer: `markdown_text` (report.md, the Rerun
text panels), `html_text` and `html_href` (report.html, summary.html), `plain_text` (JUnit
XML, whose markup ElementTree escapes). Each drops the control characters XML 1.0 forbids
(and DEL, C1 controls, lone surrogates: `rigval.base.text`, whose `terminal_text` shows them
escaped on the terminal), so no output carries terminal escapes or bytes a reader rejects.
"""

import html
import re
from urllib.parse import quote

from rigval.base.text import CONTROL_CHARACTERS

_LINE_BREAK = re.compile("\r\n?|\n|\u2028|\u2029")
_MD_ENTITIES = {"&": "&amp;", "<": "&lt;", ">": "&gt;"}
# Inline Markdown/GFM syntax: entities and HTML, backslash, code, emphasis (an `_` between two
# ASCII letters/digits cannot open or close emphasis), links, table pipes, strikethrough,
# headings, math.
_MD_INLINE = re.compile(r"[&<>]|[\\`*\[\]|~#$]|(?<![A-Za-z0-9])_|_(?![A-Za-z0-9])")
# A block marker the text would open a line with: a bullet, a thematic break or setext
# underline (`-`, `+`, `=`, followed by a space, the end or another of them), an ordered list.
_MD_BLOCK_START = re.compile(r"^(\s*)([-+=])(?=[\s+=-]|$)|^(\s*\d{1,9})([.)])(?=\s|$)")


def plain_text(value: object) -> str:
    """`value` as a string without the control characters no report may carry; as such an
    XML 1.0 attribute or text value (ElementTree escapes `<`, `&` and quotes)."""
    return CONTROL_CHARACTERS.sub("", str(value))


def markdown_text(value: object) -> str:
    """`value` as Markdown inline text that renders verbatim on one line: safe in a table
    cell, a list item or a heading, with no HTML, link, code or emphasis of its own."""
    text = _LINE_BREAK.sub(" ", plain_text(value))
    text = _MD_INLINE.sub(lambda m: _MD_ENTITIES.get(m[0]) or "\\" + m[0], text)
    return _MD_BLOCK_START.sub(lambda m: f"{m[1]}\\{m[2]}" if m[2] else f"{m[3]}\\{m[4]}", text)


def html_text(value: object) -> str:
    """`value` as HTML text, safe in element content and in a quoted attribute."""
    return html.escape(plain_text(value), quote=True)


def html_href(path: object) -> str:
    """A relative path as a quoted href attribute value: percent-encoded, so it can never
    become a `javascript:` or other scheme URL, then HTML-escaped."""
    return html_text(quote(plain_text(path)))
