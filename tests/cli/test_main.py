"""The `rigval` entry point: help, version, and one-line errors for user mistakes."""

import subprocess
import sys

import rigval
from rigval.cli.main import main


def test_version_prints_package_version(capsys):
    try:
        main(["--version"])
    except SystemExit as exc:
        assert exc.code == 0
    assert capsys.readouterr().out.strip() == f"rigval {rigval.__version__}"


def test_help_lists_subcommands(capsys):
    try:
        main(["--help"])
    except SystemExit as exc:
        assert exc.code == 0
    out = capsys.readouterr().out
    assert "COMMAND" in out and "rigval demo" in out


def test_unknown_subcommand_is_one_line_exit_2():
    proc = subprocess.run(
        [sys.executable, "-m", "rigval.cli.main", "no-such-command"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "Traceback" not in proc.stderr


def test_closed_stdout_pipe_is_no_traceback():
    """`rigval ... | head`: the reader is gone before rigval writes; no traceback, exit 0."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "rigval.cli.main", "schedule", "--kind", "general", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()
    stderr = proc.stderr.read().decode()
    assert proc.wait() == 0
    assert "Traceback" not in stderr and "BrokenPipe" not in stderr
