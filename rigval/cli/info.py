"""`rigval info`: what a recording (or the segments of one session) holds."""

NAME = "info"
HELP = ("show a recording's buses, frames per bus and ID, decoded channels, metadata, gaps "
        "and damaged chunks")
ORDER = 40


def add_arguments(parser) -> None:
    parser.add_argument("paths", nargs="+", metavar="PATH",
                        help="recording, or a directory / the files of one rotated session "
                        "(missing segments are listed)")
    parser.add_argument("--json", action="store_true", help="print JSON")


def run(args) -> int:
    """Print the summary; a damaged recording then ends with the one-line error (exit 2)."""
    import json

    from rigval.acquisition.recording_damage import damage_message
    from rigval.acquisition.recording_info import format_summary, summarize
    from rigval.acquisition.session_files import (
        format_session_summary,
        open_session,
        summarize_session,
    )
    from rigval.base.errors import RigvalError

    session = open_session(args.paths, allow_gaps=True, skip_damaged=True)  # lists them all
    if len(session.paths) == 1 and not session.missing:
        summary, text = summarize(session.paths[0], index=session.first_index), format_summary
        parts = [summary]
    else:
        summary, text = summarize_session(session), format_session_summary
        parts = summary["segments"]
    print(json.dumps(summary, indent=2) if args.json else text(summary))
    for part in parts:  # the first damaged file's error: `rigval recover` takes one file
        if part["damaged_chunks"]:
            raise RigvalError(damage_message(part["file"], part["damaged_chunks"]))
    return 0
