"""`rigval import` of a trace with a DBC that only `--no-strict` accepts."""

from pathlib import Path

from rigval.acquisition.interchange.export_frames import write_frames
from rigval.acquisition.raw_frames import RawFrames
from rigval.cli.main import main


def import_strict_then_lenient(tmp_path: Path, capsys, frames: RawFrames, dbc_text: str
                               ) -> tuple[Path, str]:
    """Import `frames` (as a candump log) with the DBC: refused without `--no-strict`, with
    the error naming it and no file left, then imported with it; the recording and what the
    second import printed on stderr."""
    log = tmp_path / "trace.log"
    write_frames(log, frames, "log")
    dbc = tmp_path / "lenient.dbc"
    dbc.write_text(dbc_text)
    out = tmp_path / "x.mcap"
    assert main(["import", str(log), "--dbc", str(dbc), "-o", str(out)]) == 2
    assert "--no-strict" in capsys.readouterr().err
    assert not out.exists()
    assert main(["import", str(log), "--dbc", str(dbc), "--no-strict", "-o", str(out)]) == 0
    return out, capsys.readouterr().err
