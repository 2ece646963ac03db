"""The `rigval` command line: one module per subcommand, found by name in this package."""
