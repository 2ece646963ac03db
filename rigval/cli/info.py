"""`rigval info`: what a recording holds."""

NAME = "info"
HELP = ("show a recording's buses, frames per bus and ID, decoded channels, metadata, gaps "
        "and damaged chunks")
ORDER = 40


def add_arguments(parser) -> None:
    parser.add_argument("file", metavar="FILE.mcap", help="recording")
    parser.add_argument("--json", action="store_true", help="print JSON")


def run(args) -> int:
    """Print the summary; a damaged recording then ends with the one-line error (exit 2)."""
    import json

    from rigval.acquisition.recording_damage import damage_message
    from rigval.acquisition.recording_info import format_summary, summarize
    from rigval.base.errors import RigvalError

    summary = summarize(args.file)
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    if summary["damaged_chunks"]:
        raise RigvalError(damage_message(args.file, summary["damaged_chunks"]))
    return 0
