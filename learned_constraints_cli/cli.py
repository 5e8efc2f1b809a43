"""The ``learned-constraints`` command line: a thin layer over the library.

Every sub-command lives in ``learned_constraints_cli/commands/<name>.py`` and provides
``add_parser(subparsers)``, which registers its arguments and sets ``run(args) -> int``.
Exit status: 0 success, 1 the job ran but did not succeed (no plan found), 2 bad input or usage
(one line on stderr, no traceback), 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from learned_constraints.exceptions import LearnedConstraintsError

COMMANDS = ("dataset", "train", "evaluate", "plan", "benchmark", "export")


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line on stderr and exit status 2."""

    def error(self, message: str) -> None:
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available sub-command."""
    parser = _OneLineParser(
        prog="learned-constraints",
        description="Learn equality constraints from demonstrations and plan on them with OMPL.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, parser_class=_OneLineParser)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"learned_constraints_cli.commands.{name}")
        except ModuleNotFoundError as error:
            if error.name != f"learned_constraints_cli.commands.{name}":
                raise
            continue
        module.add_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args))
    except LearnedConstraintsError as error:
        sys.stderr.write(f"learned-constraints {args.command}: error: {error}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"learned-constraints {args.command}: interrupted; earlier files are left as they were.\n")
        return 130


if __name__ == "__main__":
    sys.exit(main())
