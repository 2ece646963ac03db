"""`rigval info`: what a recording holds."""

NAME = "info"
HELP = "show a recording's buses, frames per bus and ID, decoded channels, metadata, gaps"
ORDER = 40


def add_arguments(parser) -> None:
    parser.add_argument("file", metavar="FILE.mcap", help="recording")
    parser.add_argument("--json", action="store_true", help="print JSON")


def run(args) -> int:
    import json

    from rigval.acquisition.recording_info import format_summary, summarize

    summary = summarize(args.file)
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0
