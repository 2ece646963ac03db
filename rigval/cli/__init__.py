"""The `rigval` command line: one module per subcommand, found by name in this package."""

from rigval.base.deferred_imports import defer_unused_imports

defer_unused_imports()


def add_signal_map_option(parser) -> None:
    """`--signal-map FILE.toml`, shared by the subcommands that decode or attach signals."""
    parser.add_argument("--signal-map", metavar="FILE.toml",
                        help="map canonical signals to this DBC's signals (with unit and sign "
                        "conversion); at analysis it wins over the recording's attached map")


def add_storage_options(parser) -> None:
    """`--storage-option KEY=VALUE` and `--cache DIR`, for the subcommands that read (or
    write) URLs: s3://, gs://, az://, http(s):// (docs/remote.md)."""
    parser.add_argument("--storage-option", action="append", metavar="KEY=VALUE",
                        help="fsspec storage option for URLs (repeatable; e.g. "
                        "endpoint_url=http://127.0.0.1:9000, anon=true, "
                        "client_kwargs.region_name=eu-west-1); credentials are better left "
                        "to the environment (AWS_*, FSSPEC_S3_*). Never written to outputs")
    parser.add_argument("--cache", metavar="DIR",
                        help="keep the blocks read from URLs in DIR (fsspec block cache), so "
                        "a second read of them is local")


def apply_storage_options(args) -> None:
    """Make the parsed storage options the ones every URL is opened with."""
    from rigval.base.storage import configure, parse_storage_options

    configure(parse_storage_options(args.storage_option), args.cache)
