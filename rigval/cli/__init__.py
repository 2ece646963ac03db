"""The `rigval` command line: one module per subcommand, found by name in this package."""


def add_signal_map_option(parser) -> None:
    """`--signal-map FILE.toml`, shared by the subcommands that decode or attach signals."""
    parser.add_argument("--signal-map", metavar="FILE.toml",
                        help="map canonical signals to this DBC's signals (with unit and sign "
                        "conversion); at analysis it wins over the recording's attached map")
