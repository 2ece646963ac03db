"""`rigval view`: open a recording or report.rrd in the Rerun viewer, or say how to."""

NAME = "view"
HELP = "open FILE.mcap or report.rrd in the Rerun viewer (or print how to)"
ORDER = 42

VIEWABLE_SUFFIXES = (".rrd", ".mcap", ".rbl")


def add_arguments(parser) -> None:
    parser.add_argument("file", metavar="FILE", help="a recording (.mcap) or a report (.rrd)")


def rerun_executable() -> str:
    """The `rerun` CLI of this environment (beside the interpreter), else the one on PATH."""
    import shutil
    import sys
    from pathlib import Path

    beside = Path(sys.executable).with_name("rerun")
    return str(beside) if beside.exists() else (shutil.which("rerun") or "rerun")


def has_display() -> bool:
    import os

    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def run(args) -> int:
    import subprocess
    from pathlib import Path

    from rigval.errors import RigvalError

    path = Path(args.file)
    if not path.is_file():
        raise RigvalError(f"file not found: {path}")
    if path.suffix.lower() not in VIEWABLE_SUFFIXES:
        raise RigvalError(
            f"{path}: cannot view {path.suffix or 'a file without suffix'} "
            f"(expected {', '.join(VIEWABLE_SUFFIXES)})"
        )
    exe = rerun_executable()
    if not has_display():
        print(
            f"no display here (DISPLAY/WAYLAND_DISPLAY unset): open it with `rerun {path}` on a "
            f"machine with a display, or serve it to a browser with `{exe} --serve-web {path}`"
        )
        return 0
    try:
        subprocess.Popen(
            [exe, str(path)],
            start_new_session=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    except OSError as exc:
        raise RigvalError(f"cannot start the Rerun viewer {exe}: {exc}") from None
    print(f"opened {path} in the Rerun viewer")
    return 0
