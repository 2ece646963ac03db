"""Entry point of the `rigval` command: builds the parser from the subcommand modules.

Each module in this package other than `main` is a subcommand. It defines `NAME`, `HELP`,
`add_arguments(parser)` and `run(args) -> int`, and imports heavy libraries inside `run`
so that `rigval --help` stays fast and a missing optional dependency breaks only its command.
"""

import argparse
import importlib
import os
import pkgutil
import sys
from types import ModuleType

import rigval
import rigval.cli
from rigval.base.errors import RigvalError
from rigval.base.text import escaped_output


def _subcommand_modules() -> list[ModuleType]:
    names = sorted(m.name for m in pkgutil.iter_modules(rigval.cli.__path__) if m.name != "main")
    modules = [importlib.import_module(f"rigval.cli.{name}") for name in names]
    return sorted(modules, key=lambda m: (getattr(m, "ORDER", 50), m.NAME))


class _Parser(argparse.ArgumentParser):
    """argparse, but usage errors are one line and exit 2 (no usage dump)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    """Return the `rigval` parser with every subcommand attached."""
    parser = _Parser(
        prog="rigval",
        description="Acquire, simulate, analyse and report electric-powertrain rig tests.",
        epilog="New here? Run `rigval demo`, then `rigval COMMAND --help`.",
    )
    parser.add_argument("--version", action="version", version=f"rigval {rigval.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module in _subcommand_modules():
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; user mistakes print one line and return exit code 2. What it
    prints shows control characters escaped (`rigval.base.text.escaped_output`)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    with escaped_output():
        return _run(args)


def _run(args) -> int:
    """The subcommand, its errors as one line each."""
    try:
        code = int(args._run(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, inside the handler below
        return code
    except RigvalError as exc:
        sys.stderr.write(f"rigval {args.command}: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"rigval {args.command}: interrupted\n")
        return 130
    except BrokenPipeError:  # `rigval info FILE | head`: the reader left, which is no error
        sys.stderr.close()
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
