"""Command line: ``ident <command>``. Parse, call one library function, write, print.

Each command lives in its own module of this package with two functions,
``add_parser(subparsers)`` and ``run(args) -> int``. Errors: an
:class:`~ident.errors.InputError` (bad usage or input) prints one line on stderr and
exits with 2; a :class:`~ident.errors.FitError` (a computation failed) exits with 1.
numpy, scipy, casadi and matplotlib are imported inside the commands, so that
``ident --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

COMMANDS = ("generate", "fit_static", "fit_plant", "fit_gms", "validate", "demo")


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors in one line with exit code 2."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser with every available command."""
    parser = _Parser(
        prog="ident",
        description="Identify friction in precision drives and test friction compensators in closed loop.",
    )
    from ident import __version__

    parser.add_argument("--version", action="version", version=f"friction-ident {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"ident.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"ident.cli.{name}":
                continue  # command not built yet
            raise
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ident`` console script."""
    from ident.errors import FitError, InputError

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage error (2) or --help / --version (0)
        return exc.code if isinstance(exc.code, int) else 2
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.run(args) or 0)
    except BrokenPipeError:
        # Output piped into a pager or `head` that closed early: stop quietly.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except InputError as exc:
        print(f"ident {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except FitError as exc:
        print(f"ident {args.command}: failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"ident {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
