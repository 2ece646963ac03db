"""What the `rigval` command prints from a recording, a DBC or a user file shows control
characters escaped: hostile metadata cannot drive the terminal."""

import can
import pytest

from rigval.acquisition.recording_writer import RecordingWriter
from rigval.base.text import TerminalStream, terminal_text
from rigval.cli.main import main

HOSTILE = "\x1b[2J\x1b]0;owned\x07op\x9berator\x00"


@pytest.mark.parametrize(("text", "shown"), [
    ("plain text\twith tab\r\nand lines", "plain text\twith tab\r\nand lines"),
    ("\x1b[31mred", "\\x1b[31mred"),
    ("bell\x07 nul\x00 del\x7f csi\x9b", "bell\\x07 nul\\x00 del\\x7f csi\\x9b"),
    ("lone \ud800 surrogate, non-char \ufffe", "lone \\ud800 surrogate, non-char \\ufffe"),
    ("ünïcødé ✓", "ünïcødé ✓"),
])
def test_terminal_text_shows_controls_escaped(text, shown):
    assert terminal_text(text) == shown


def test_terminal_stream_escapes_writes_and_passes_the_rest_through(tmp_path):
    with open(tmp_path / "out.txt", "w", encoding="utf-8") as raw:
        stream = TerminalStream(raw)
        assert stream.write("a\x1bb") == 3  # the caller's count, as TextIO.write returns
        stream.writelines(["\x07", "\n"])
        assert stream.name == raw.name and not stream.isatty()
    assert (tmp_path / "out.txt").read_text() == "a\\x1bb\\x07\n"


def _hostile_recording(path):
    with RecordingWriter(path) as writer:
        writer.add_bus("can0", config={"interface": HOSTILE})
        writer.add_session_metadata({"operator": HOSTILE, "cycle": "nedc"})
        writer.write_messages("can0", [can.Message(timestamp=1.0 + i, arbitration_id=0x10,
                                                   data=[i], is_extended_id=False)
                                       for i in range(3)])


def test_info_prints_hostile_metadata_escaped(tmp_path, capsys):
    path = tmp_path / "hostile.mcap"
    _hostile_recording(path)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "\\x1b[2J\\x1b]0;owned\\x07op\\x9berator\\x00" in out
    assert terminal_text(out) == out  # nothing left for the terminal to obey


def test_an_error_naming_a_hostile_path_is_one_escaped_line(tmp_path, capsys):
    assert main(["info", str(tmp_path / "no\x1b[8mfile.mcap")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no\\x1b[8mfile.mcap" in err and "\x1b" not in err
