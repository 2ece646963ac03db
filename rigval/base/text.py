"""Text from recordings, DBCs and user files is data: the control characters no output may
carry, and their visible form for the terminal, where they could move the cursor, retitle the
window or hide a line (an ESC sequence in a recording's metadata)."""

import contextlib
import re
import sys
from collections.abc import Iterator
from typing import TextIO

# C0 controls but tab/LF/CR, DEL, C1 controls, lone surrogates, and the non-characters U+FFFE/F.
CONTROL_CHARACTERS = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\ud800-\udfff\ufffe\uffff]")


def terminal_text(text: str) -> str:
    """`text` with each control character shown as its escape (`\\x1b`, `\\ud800`), so a
    terminal prints it instead of obeying it; tab, line feed and carriage return stay."""
    return CONTROL_CHARACTERS.sub(
        lambda m: f"\\x{ord(m[0]):02x}" if ord(m[0]) < 0x100 else f"\\u{ord(m[0]):04x}", text)


class TerminalStream:
    """A text stream that writes control characters escaped; all else is the stream's."""

    def __init__(self, stream: TextIO):
        self._stream = stream

    def write(self, text: str) -> int:
        self._stream.write(terminal_text(text))
        return len(text)

    def writelines(self, lines) -> None:
        for line in lines:
            self.write(line)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


@contextlib.contextmanager
def escaped_output() -> Iterator[None]:
    """sys.stdout and sys.stderr as TerminalStreams for the duration of a command: what
    the `rigval` command prints shows control characters escaped."""
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = TerminalStream(saved[0]), TerminalStream(saved[1])
    try:
        yield
    finally:
        sys.stdout, sys.stderr = saved
