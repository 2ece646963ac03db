"""`rigval recover`: rebuild the index of a recording whose logger died."""

NAME = "recover"
HELP = "rebuild a truncated MCAP recording (killed logger) into a complete file"
ORDER = 40


def add_arguments(parser) -> None:
    parser.add_argument("input", metavar="IN.mcap", help="truncated or damaged recording")
    parser.add_argument("-o", "--output", required=True, metavar="OUT.mcap",
                        help="recovered recording to write")


def run(args) -> int:
    from rigval.acquisition.recover import recover

    result = recover(args.input, args.output)
    state = ("was complete" if result.was_complete
             else f"torn tail at byte {result.truncated_at} dropped")
    damaged = f", {result.damaged_chunks} damaged chunks skipped" if result.damaged_chunks else ""
    print(f"recovered {result.frames} frames ({result.messages} messages in {result.chunks} "
          f"chunks{damaged}) to {args.output}; input {state}")
    return 0
